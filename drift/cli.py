"""``python -m drift simulate``: one closed loop of one controller in one variant, from a shell.

::

    python -m drift simulate --controller {nmpc,kmpc,lqr} --variant {paper,soft,offset_free}
        [--mu MU] [--dC DC] [--dx0 DVY DGAMMA DVX] [--steps N] [--disturbance] [--json] [--plot FILE]

``--mu`` and ``--dC`` perturb the plant (:func:`drift.studies.dependable.run_scenario`); ``--json`` prints
:meth:`~drift.studies.dependable.ScenarioRun.as_json`, else a summary; ``--plot FILE`` saves the states and inputs.
Every value is checked before the closed loop runs: a value that is not physical, a number of steps above
:data:`MAX_STEPS`, or a plot file that cannot be written exits with status 2 and a message naming it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from .arguments import bounded
from .vehicle.params import PAPER_PARAMS

__all__ = ["simulate_main", "CONTROLLERS", "VARIANTS", "PLOT_FORMATS", "MAX_STEPS", "MU_MAX"]

MAX_STEPS = 10_000
"""Largest ``--steps``: 100 s of driving at T_s = 0.01 s."""

CONTROLLERS = ("nmpc", "kmpc", "lqr")
"""The values of ``--controller``: :data:`drift.studies.dependable.CONTROLLERS`, typed here so that the arguments are
checked before any solver is imported (tests/test_cli.py checks that they are the same)."""

VARIANTS = ("paper", "soft", "offset_free")
"""The values of ``--variant``: :data:`drift.scenarios.VARIANTS`, typed here for the same reason."""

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


def _parser(prog: str) -> argparse.ArgumentParser:
    c_x, c_y = PAPER_PARAMS.C_x, PAPER_PARAMS.C_y
    p = argparse.ArgumentParser(prog=prog, description="Run one closed loop of a drift controller.")
    p.add_argument("--controller", required=True, choices=CONTROLLERS, help="nmpc (36), kmpc (43) or lqr (36)")
    p.add_argument("--variant", default="paper", choices=VARIANTS, help="paper (default), soft or offset_free")
    p.add_argument(
        "--mu",
        type=bounded(0.0, MU_MAX, low_open=True, why="a tire-road friction coefficient"),
        default=None,
        help=f"the plant's friction coefficient, in (0, {MU_MAX:g}] (Table 1's {PAPER_PARAMS.mu:g} by default)",
    )
    p.add_argument(
        "--dC",
        type=bounded(-c_x, -c_y, why=f"C_x + dC >= 0 and C_y + dC <= 0 with C_x = {c_x:g}, C_y = {c_y:g}"),
        default=0.0,
        help=f"added to the plant's C_x = {c_x:g} and C_y = {c_y:g}, in [{-c_x:g}, {-c_y:g}] so that both keep "
        "Table 1's signs and the air forces resist the drift (default 0)",
    )
    p.add_argument(
        "--dx0",
        type=bounded(),
        nargs=3,
        metavar=("DVY", "DGAMMA", "DVX"),
        default=None,
        help="initial deviation (m/s, rad/s, m/s) in Delta X (17b), v_x > 0; the paper's by default",
    )
    p.add_argument(
        "--steps",
        type=bounded(1, MAX_STEPS, integer=True),
        default=500,
        help=f"closed-loop steps of 0.01 s, 1 to {MAX_STEPS} (default 500)",
    )
    p.add_argument("--disturbance", action="store_true", help="add the disturbance d(k) of eq. (47)")
    p.add_argument("--json", action="store_true", help="print the run as JSON")
    p.add_argument(
        "--plot",
        type=_plot_file,
        default=None,
        metavar="FILE",
        help="save states and inputs to FILE in an existing directory, in its suffix's format (png, pdf, svg, ...)",
    )
    return p


def _summary(payload: dict) -> str:
    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.3f} %"

    lines = [
        f"{payload['controller']} ({payload['variant']}) on mu = {payload['plant']['mu']:g}, "
        f"C_x = {payload['plant']['C_x']:g}, C_y = {payload['plant']['C_y']:g}"
        + (", with the disturbance (47)" if payload["plant"]["disturbance"] else ""),
        f"steps {len(payload['u_commanded'])}, solver failures {payload['solver_failures']}, reference fallbacks "
        f"{payload['reference_fallbacks']}, capped steps {payload['capped_steps']}, slack steps "
        f"{payload['slack_steps']}, clipped steps {payload['clipped_steps']}, flagged targets "
        f"{payload['flagged_targets']}",
        f"settled error {pct(payload['settled_error'])}, on the tracked outputs {payload['tracked']} "
        f"{pct(payload['settled_error_tracked'])} (last 50 samples)",
    ]
    if payload["terminated"]:
        lines.append(payload["terminated"])
    return "\n".join(lines)


def simulate_main(argv: Sequence[str] | None = None, prog: str = "python -m drift simulate") -> int:
    """Command line ``python -m drift simulate`` (module docstring); exit status 0, or 2 for a bad argument.

    Parameters
    ----------
    argv : sequence of str, optional
        Default: ``sys.argv[1:]``.
    prog : str
        Program name in the usage text.
    """
    parser = _parser(prog)
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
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
    payload = scenario.as_json()
    if args.plot is not None:
        from .plots.closed_loop import figure_states_and_inputs
        from .plots.style import save_figure_to, use_style
        from .vehicle.constraints import Box

        use_style()
        system = scenario.run.system
        u_abs = Box(system.input_set.lb + system.u_ref, system.input_set.ub + system.u_ref, system.input_set.names)
        label = f"{args.controller} ({args.variant})"
        fig = figure_states_and_inputs({label: scenario.run}, system.x_ref, system.u_ref, input_limits=u_abs)
        save_figure_to(fig, args.plot)
    print(json.dumps(payload) if args.json else _summary(payload))
    return 0
