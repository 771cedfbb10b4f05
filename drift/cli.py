"""``python -m drift simulate``: one closed loop of one controller in one variant, from a shell, and its verdict.

::

    python -m drift simulate --controller {nmpc,kmpc,lqr} --variant {paper,soft,offset_free}
        [--mu MU] [--dC DC] [--dx0 DVY DGAMMA DVX] [--steps N] [--disturbance] [--tolerance TOL] [--json]
        [--plot FILE]

``--mu`` and ``--dC`` perturb the plant (:func:`drift.studies.dependable.run_scenario`); the command prints whether
the loop settled (:meth:`~drift.studies.dependable.ScenarioRun.verdict`) and what it counted, each term explained
(:data:`TERMS`), or with ``--json`` :meth:`~drift.studies.dependable.ScenarioRun.as_json` with the same ``verdict``;
``--plot FILE`` saves the states and inputs (:func:`drift.plots.scenario.figure_scenario`).

Exit status (:data:`EXIT_STATUS`): 0 settled without a solver failure, 1 not settled (or the plant stopped), 2 a bad
argument, 3 settled with solver failures.
Every value is checked before the closed loop runs: a value that is not physical, a number of steps above
:data:`MAX_STEPS`, or a plot file that cannot be written exits with status 2 and a message naming it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path

from .arguments import bounded
from .vehicle.params import PAPER_PARAMS

__all__ = [
    "simulate_main",
    "exit_status",
    "CONTROLLERS",
    "VARIANTS",
    "PLOT_FORMATS",
    "MAX_STEPS",
    "MU_MAX",
    "TOLERANCE",
    "WINDOW",
    "EXIT_SETTLED",
    "EXIT_NOT_SETTLED",
    "EXIT_BAD_ARGUMENT",
    "EXIT_SOLVER_FAILURES",
    "EXIT_STATUS",
    "TERMS",
]

MAX_STEPS = 10_000
"""Largest ``--steps``: 100 s of driving at T_s = 0.01 s."""

CONTROLLERS = ("nmpc", "kmpc", "lqr")
"""The values of ``--controller``: :data:`drift.studies.dependable.CONTROLLERS`, typed here so that the arguments are
checked before any solver is imported (tests/test_cli.py checks that they are the same)."""

VARIANTS = ("paper", "soft", "offset_free")
"""The values of ``--variant``: :data:`drift.scenarios.VARIANTS`, typed here for the same reason."""

TOLERANCE = 0.05
"""Default of ``--tolerance``: :data:`drift.studies.dependable.SETTLE_TOLERANCE`, typed here for the same reason."""

WINDOW = 50
"""Samples the verdict judges: :data:`drift.studies.dependable.SETTLE_WINDOW`, typed here for the same reason."""

EXIT_SETTLED, EXIT_NOT_SETTLED, EXIT_BAD_ARGUMENT, EXIT_SOLVER_FAILURES = 0, 1, 2, 3
"""Exit statuses of :func:`simulate_main` (:data:`EXIT_STATUS`)."""

EXIT_STATUS = {
    EXIT_SETTLED: "settled, no solver failure",
    EXIT_NOT_SETTLED: "did not settle (or the plant stopped), whatever the solver failures",
    EXIT_BAD_ARGUMENT: "a bad argument: nothing ran",
    EXIT_SOLVER_FAILURES: "settled, but at least one solve failed and its fallback input was applied",
}
"""Exit status -> what it means."""

TERMS = {
    "settled": f"the run is complete and the judged outputs stay within the tolerance of their reference over the "
    f"last {WINDOW} samples (0.5 s), the error being max |y - y_ref| / |y_ref|; judged are the sideslip beta and the "
    "yaw rate gamma for offset_free (which holds them without offset and lets v_x settle off its reference), the "
    "three states v_y, gamma, v_x otherwise",
    "solver failures": "steps whose solve failed; the controller's fallback input was applied",
    "reference fallbacks": "steps where the real-time solver failed and its reference solver answered (solved steps)",
    "capped steps": "steps answered by the solver's best iterate after its iteration cap (solved steps)",
    "steps with slack": "steps whose plan used the slack of a softened state or terminal constraint (soft, "
    "offset_free)",
    "clipped steps": "steps whose commanded force exceeded the plant's tire friction limits mu F_z (4a), (4b) and was "
    "saturated there: what the tires do; a controller that plans at the limits, as at a drift, is clipped often, "
    "which is expected",
    "rejected targets": "steps whose new steady-state target the offset-free controller rejected (not converged, or "
    "outside the state set, the input set or the target margin) and kept the previous one; flagged_targets in the "
    "JSON",
}
"""The terms of the report, as ``--help`` explains them."""

_CONTROLLER_HELP = (
    "nmpc: the NMPC of Problem 1 (Section 4.1) at the drift reference (36), solved by the real-time SQP; "
    "kmpc: the Koopman-MPC of Problem 3, the QP of Problem 2 (Section 4.2), at the reference (43), solved by DAQP; "
    "lqr: the LQR state feedback (40) at (36), unconstrained, only in the paper variant. Required."
)
_VARIANT_HELP = (
    "paper: as published, with hard state and terminal constraints; soft: those constraints softened by slacks with "
    "an exact l1 penalty, so that every step has a plan; offset_free: soft, plus a disturbance observer and a "
    "steady-state target that hold the sideslip beta and the yaw rate gamma without offset (default: %(default)s)"
)

PLOT_FORMATS = ("eps", "jpeg", "jpg", "pdf", "png", "ps", "svg", "svgz", "tif", "tiff", "webp")
"""The suffixes ``--plot`` accepts: formats matplotlib writes with its own backends (a subset of
:func:`drift.plots.style.figure_formats`, typed here so that a bad path is refused before matplotlib is imported)."""

MU_MAX = 2.0
"""Largest ``--mu``: no tire-road friction coefficient exceeds 2."""


def _plot_file(text: str) -> Path:
    """The ``--plot`` path, if matplotlib writes its suffix and its directory exists and takes a new file."""
    path, formats = Path(text), PLOT_FORMATS
    if path.suffix.lstrip(".").lower() not in formats:
        raise argparse.ArgumentTypeError(f"cannot write a figure to {text!r}: its suffix is not one of {formats}")
    if path.is_dir() or not path.parent.is_dir():
        what = "it is a directory" if path.is_dir() else f"{str(path.parent)!r} is no directory"
        raise argparse.ArgumentTypeError(f"cannot write a figure to {text!r}: {what}")
    try:  # the real test of writing, which os.access cannot give (root, read-only or virtual file systems)
        if path.exists():
            path.open("ab").close()
        else:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
            os.close(fd)
            path.unlink()
    except OSError as exc:
        where = "the file" if path.exists() else f"the directory {str(path.parent)!r}"
        message = f"cannot write a figure to {text!r}: {where} is not writable ({exc.strerror})"
        raise argparse.ArgumentTypeError(message) from None
    return path


def _epilog() -> str:
    width = max(len(t) for t in TERMS) + 2
    terms = "\n".join(f"  {t:{width}s}{text}" for t, text in TERMS.items())
    status = "\n".join(f"  {code}  {text}" for code, text in EXIT_STATUS.items())
    return f"what the report counts:\n{terms}\n\nexit status:\n{status}"


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's lines and wraps each term of it at the terminal's width."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        lines = []
        for line in text.splitlines():
            gap = line.find("  ", len(line) - len(line.lstrip()))  # the text of a term starts after its name
            hang = len(line) - len(line[gap:].lstrip()) if gap > 0 else 0
            lines.append(textwrap.fill(line, width, subsequent_indent=" " * hang) if line else "")
        return "\n".join(indent + line for line in lines)


def _parser(prog: str) -> argparse.ArgumentParser:
    c_x, c_y = PAPER_PARAMS.C_x, PAPER_PARAMS.C_y
    p = argparse.ArgumentParser(
        prog=prog,
        description="Run one closed loop of a drift controller on a plant whose friction and air-resistance "
        "coefficients may differ from those of the controller's model (Table 1), and say whether it settled.",
        epilog=_epilog(),
        formatter_class=_HelpFormatter,
    )
    p.add_argument("--controller", required=True, choices=CONTROLLERS, help=_CONTROLLER_HELP)
    p.add_argument("--variant", default="paper", choices=VARIANTS, help=_VARIANT_HELP)
    p.add_argument(
        "--mu",
        type=bounded(0.0, MU_MAX, low_open=True, why="a tire-road friction coefficient"),
        default=PAPER_PARAMS.mu,
        help=f"the plant's tire-road friction coefficient, in (0, {MU_MAX:g}]; the controller keeps Table 1's "
        "(default: %(default)g, Table 1's)",
    )
    p.add_argument(
        "--dC",
        type=bounded(-c_x, -c_y, why=f"C_x + dC >= 0 and C_y + dC <= 0 with C_x = {c_x:g}, C_y = {c_y:g}"),
        default=0.0,
        help=f"added to the plant's C_x = {c_x:g} and C_y = {c_y:g}, in [{-c_x:g}, {-c_y:g}] so that both keep "
        "Table 1's signs and the air forces resist the drift (default: %(default)g)",
    )
    p.add_argument(
        "--dx0",
        type=bounded(),
        nargs=3,
        metavar=("DVY", "DGAMMA", "DVX"),
        default=None,
        help="initial deviation (m/s, rad/s, m/s) in Delta X (17b), v_x > 0 (default: the paper's, Delta x_0 = "
        "-1.2 0.2 -2 of Section 4.1 for nmpc and lqr, Delta x_D(0) = -1 0.2 -2 of Section 4.2 for kmpc)",
    )
    p.add_argument(
        "--steps",
        type=bounded(1, MAX_STEPS, integer=True),
        default=500,
        help=f"closed-loop steps of 0.01 s, 1 to {MAX_STEPS} (default: %(default)s, 5 s)",
    )
    p.add_argument(
        "--disturbance",
        action="store_true",
        help="add the disturbance d(k) of eq. (47) to the plant's state over steps 55 to 65 (default: off)",
    )
    p.add_argument(
        "--tolerance",
        type=bounded(0.0, 1.0, low_open=True, why="a relative error"),
        default=TOLERANCE,
        help=f"largest settled error of a settled run, relative to the reference, over the last {WINDOW} samples "
        "(default: %(default)g, 5 %%)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object: the plant, states, commanded and applied inputs, counts, settled errors and the "
        "'verdict' (default: off, a report in words)",
    )
    p.add_argument(
        "--plot",
        type=_plot_file,
        default=None,
        metavar="FILE",
        help="save states and inputs to FILE in an existing directory, in its suffix's format (png, pdf, svg, ...) "
        "(default: no plot)",
    )
    return p


def exit_status(verdict: dict) -> int:
    """The exit status (:data:`EXIT_STATUS`) of a verdict (:meth:`~drift.studies.dependable.ScenarioVerdict.as_dict`).

    Parameters
    ----------
    verdict : dict
        With ``settled`` and ``solver_failures``.
    """
    if not verdict["settled"]:
        return EXIT_NOT_SETTLED
    return EXIT_SOLVER_FAILURES if verdict["solver_failures"] else EXIT_SETTLED


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.3g} %"


_NAMES = {"vy": "v_y", "gamma": "gamma", "vx": "v_x", "beta": "beta"}


def _report(payload: dict, rejected: str = "") -> str:
    """The verdict and the counts in words (module docstring); ``rejected``: the targets' flags, counted."""
    v, plant = payload["verdict"], payload["plant"]
    judged = ", ".join(_NAMES[n] for n in v["judged"])
    what = "tracked outputs" if payload["variant"] == "offset_free" else "states"
    head = (
        f"{payload['controller']} ({payload['variant']} variant) on a plant with mu = {plant['mu']:g}, "
        f"C_x = {plant['C_x']:g}, C_y = {plant['C_y']:g}"
        + (", the disturbance (47)" if plant["disturbance"] else "")
        + f"; {v['steps']} steps of {payload['Ts']:g} s"
    )
    window = f"over the last {v['window']} samples"
    if v["settled"]:
        verdict = f"settled: the {what} {judged} within {_pct(v['error'])} of the reference {window}"
    elif v["terminated"]:
        verdict = f"not settled: {v['terminated']}"
    elif v["error"] is None:
        verdict = f"not settled: {v['reason']}"
    else:
        verdict = f"not settled: the {what} {judged} are {_pct(v['error'])} from the reference {window}"
    lines = [head, f"{verdict} (tolerance {_pct(v['tolerance'])})"]
    other, key = ("states v_y, gamma, v_x", "settled_error")
    if payload["variant"] != "offset_free":
        other, key = ("tracked outputs beta, gamma", "settled_error_tracked")
    if payload[key] is not None:
        lines.append(f"  the {other}: {_pct(payload[key])} from the reference (not judged)")
    counts = {
        "solver failures": v["solver_failures"],
        "reference fallbacks": v["reference_fallbacks"],
        "capped steps": v["capped_steps"],
        "steps with slack": v["slack_steps"],
        "clipped steps": v["clipped_steps"],
    }
    if payload["variant"] == "offset_free":
        counts["rejected targets"] = v["flagged_targets"]
    short = {
        "solver failures": "solves that failed; the fallback input was applied",
        "reference fallbacks": "answered by the reference solver where the real-time one failed",
        "capped steps": "answered by the solver's best iterate after its iteration cap (solved)",
        "steps with slack": "plans that used the slack of a softened constraint",
        "clipped steps": f"commanded forces saturated at the plant's friction limits mu F_z, mu = {plant['mu']:g}",
        "rejected targets": "new steady-state targets rejected, the previous one kept" + rejected,
    }
    for term, n in counts.items():
        lines.append(f"{term:20s}{n:6d}  {short[term]}")
    if v["clipped_steps"]:
        note = (
            "clipping is what the tires do with a force beyond their friction limits: a controller that plans at its "
            "limits, as at a drift, is clipped often, the more so on a plant with less friction than its model; "
            "expected, not a failure"
        )
        lines.extend(textwrap.wrap(note, 100, initial_indent="  ", subsequent_indent="  "))
    status = exit_status(v)
    lines.append(f"exit status {status}: {EXIT_STATUS[status]} (--help explains each term)")
    return "\n".join(lines)


def simulate_main(argv: Sequence[str] | None = None, prog: str = "python -m drift simulate") -> int:
    """Command line ``python -m drift simulate`` (module docstring); its exit status (:data:`EXIT_STATUS`), a bad
    argument raising ``SystemExit(2)``.

    Parameters
    ----------
    argv : sequence of str, optional
        Default: ``sys.argv[1:]``.
    prog : str
        Program name in the usage text.
    """
    parser = _parser(prog)
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))  # SystemExit(2) for a bad argument
    from .studies.dependable import run_scenario, scenario_system

    if args.dx0 is not None:  # Delta X (17b) admits v_x = 0, where the model (3) is not defined
        v_x = scenario_system(args.controller).x_ref[2] + args.dx0[2]
        if not v_x > 0:
            parser.error(f"argument --dx0: DVX = {args.dx0[2]:g} gives v_x = {v_x:g} m/s; the model (3) needs v_x > 0")
    try:
        scenario = run_scenario(
            args.controller,
            args.variant,
            mu=args.mu,
            dC=args.dC,
            dx0=args.dx0,
            steps=args.steps,
            disturbance=args.disturbance,
        )
    except ValueError as exc:
        parser.exit(2, f"{prog}: error: {exc}\n")
    payload = scenario.as_json(args.tolerance)
    payload["verdict"]["exit_status"] = status = exit_status(payload["verdict"])
    if args.plot is not None:
        from .plots.scenario import save_scenario_figure

        save_scenario_figure(scenario, args.plot, args.tolerance)
    print(json.dumps(payload) if args.json else _report(payload, _target_flags(scenario)))
    return status


def _target_flags(scenario) -> str:
    """``" (outside_input_set 460, ...)"``: why the offset-free controller rejected its targets, or ``""``."""
    history = scenario.history
    if history is None or not history.flagged_steps:
        return ""
    from .control.offset_free.target import TARGET_FLAGS

    counts = [f"{name} {int(n)}" for name, n in zip(TARGET_FLAGS, history.flags.sum(axis=0)) if n]
    return f" (why: {', '.join(counts)})"
