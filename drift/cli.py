"""``python -m drift simulate``: one closed loop of one controller in one variant, from a shell.

::

    python -m drift simulate --controller {nmpc,kmpc,lqr} --variant {paper,soft,offset_free}
        [--mu MU] [--dC DC] [--dx0 DVY DGAMMA DVX] [--steps N] [--disturbance] [--json] [--plot FILE]

``--mu`` and ``--dC`` perturb the plant (:func:`drift.studies.dependable.run_scenario`); ``--json`` prints
:meth:`~drift.studies.dependable.ScenarioRun.as_json`, else a summary; ``--plot FILE`` saves the states and inputs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["simulate_main"]


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _positive(text: str) -> float:
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _steps(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _parser(prog: str) -> argparse.ArgumentParser:
    from .scenarios import VARIANTS
    from .studies.dependable import CONTROLLERS

    p = argparse.ArgumentParser(prog=prog, description="Run one closed loop of a drift controller.")
    p.add_argument("--controller", required=True, choices=CONTROLLERS, help="nmpc (36), kmpc (43) or lqr (36)")
    p.add_argument("--variant", default="paper", choices=VARIANTS, help="paper (default), soft or offset_free")
    p.add_argument("--mu", type=_positive, default=None, help="the plant's friction coefficient (Table 1's by default)")
    p.add_argument("--dC", type=_finite, default=0.0, help="added to the plant's C_x and C_y (default 0)")
    p.add_argument(
        "--dx0",
        type=_finite,
        nargs=3,
        metavar=("DVY", "DGAMMA", "DVX"),
        default=None,
        help="initial deviation (m/s, rad/s, m/s); the paper's by default",
    )
    p.add_argument("--steps", type=_steps, default=500, help="closed-loop steps of 0.01 s (default 500)")
    p.add_argument("--disturbance", action="store_true", help="add the disturbance d(k) of eq. (47)")
    p.add_argument("--json", action="store_true", help="print the run as JSON")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE", help="save states and inputs to FILE")
    return p


def _summary(payload: dict) -> str:
    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.3f} %"

    lines = [
        f"{payload['controller']} ({payload['variant']}) on mu = {payload['plant']['mu']:g}, "
        f"C_x = {payload['plant']['C_x']:g}, C_y = {payload['plant']['C_y']:g}"
        + (", with the disturbance (47)" if payload["plant"]["disturbance"] else ""),
        f"steps {len(payload['u_commanded'])}, solver failures {payload['solver_failures']}, reference fallbacks "
        f"{payload['reference_fallbacks']}, slack steps {payload['slack_steps']}, clipped steps "
        f"{payload['clipped_steps']}, flagged targets {payload['flagged_targets']}",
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
    from .studies.dependable import run_scenario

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
