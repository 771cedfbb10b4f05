"""Seeded random runs of a sweep: initial states, Monte-Carlo plant perturbations and disturbances.

Random draws use one child of ``numpy.random.SeedSequence(seed).spawn(n)`` per run, so run i does not
depend on how many runs are drawn or on the order in which they are executed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...control.validation import finite_tuple
from ...simulation import DisturbanceSpec
from .cases import RunCase

__all__ = ["random_initial_states", "random_cases", "monte_carlo_cases"]


def _children(seed: int, n: int) -> list[np.random.SeedSequence]:
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if int(n) != n or n < 0:
        raise ValueError(f"number of draws must be a non-negative integer, got {n!r}")
    return np.random.SeedSequence(int(seed)).spawn(int(n))


def random_initial_states(n: int, seed: int, half_width: Sequence[float] = (2.0, 0.3, 3.0)) -> np.ndarray:
    """n initial deviations drawn uniformly in the box |dx_i| <= half_width_i (m/s, rad/s, m/s), shape (n, 3).

    Deviation i is drawn from the i-th child of ``SeedSequence(seed)``.

    Parameters
    ----------
    n : int
        Number of deviations, >= 0.
    seed : int
        Base seed, >= 0.
    half_width : 3 floats
        Half widths of the box (m/s, rad/s, m/s), >= 0.

    Returns
    -------
    ndarray (n, 3)
        Initial deviations dx(0) (m/s, rad/s, m/s).

    Raises
    ------
    ValueError
        ``half_width`` is not 3 finite numbers >= 0, or ``n`` or ``seed`` is not a non-negative integer.
    """
    hw = np.asarray(finite_tuple(half_width, 3, "half_width"))
    if np.any(hw < 0):
        raise ValueError(f"half_width must be >= 0, got {half_width!r}")
    return np.array([np.random.default_rng(c).uniform(-hw, hw) for c in _children(seed, n)]).reshape(n, 3)


def random_cases(
    n: int,
    seed: int,
    dx0_half_width: Sequence[float] = (2.0, 0.3, 3.0),
    d_mu: tuple[float, float] = (0.0, 0.0),
    d_Cx: tuple[float, float] = (0.0, 0.0),
    d_Cy: tuple[float, float] = (0.0, 0.0),
    n_steps: int = 300,
    noise_std: Sequence[float] = (0.0, 0.0, 0.0),
) -> list[RunCase]:
    """n Monte-Carlo cases: dx0, Delta mu, Delta C_x, Delta C_y uniform in the given ranges.

    Run i uses the i-th child of ``SeedSequence(seed)`` for its draws and for
    its disturbance noise (``noise_std`` per step, m/s, rad/s, m/s).

    Parameters
    ----------
    n : int
        Number of cases, >= 0.
    seed : int
        Base seed, >= 0.
    dx0_half_width : 3 floats
        Half widths of the box of the initial deviations (m/s, rad/s, m/s).
    d_mu, d_Cx, d_Cy : (float, float)
        Ranges (low, high), low <= high, of Delta mu, Delta C_x and Delta C_y (-).
    n_steps : int
        Closed-loop steps of T_s = 0.01 s of every case.
    noise_std : 3 floats
        Standard deviation of the white state noise of eq. (47) (m/s, rad/s, m/s per step), >= 0;
        all zero: no disturbance.

    Returns
    -------
    list of RunCase
        Labelled ``"random#<i>"``, each with its own ``seed`` drawn from its child seed.

    Raises
    ------
    ValueError
        ``dx0_half_width`` is not 3 finite numbers, a range is not 2 finite numbers with low <= high,
        ``n`` or ``seed`` is not a non-negative integer, ``noise_std`` is not 3 finite numbers >= 0,
        or ``n_steps`` is not a positive integer.
    """
    hw = np.asarray(finite_tuple(dx0_half_width, 3, "dx0_half_width"))
    for name, rng_ in (("d_mu", d_mu), ("d_Cx", d_Cx), ("d_Cy", d_Cy)):
        lo, hi = finite_tuple(rng_, 2, name)
        if lo > hi:
            raise ValueError(f"{name} range must be (low, high) with low <= high, got {rng_!r}")
    noise = DisturbanceSpec(noise_std=tuple(noise_std)) if any(noise_std) else None
    out = []
    for i, child in enumerate(_children(seed, n)):
        g = np.random.default_rng(child)
        x0 = g.uniform(-hw, hw)
        m, cx, cy = (float(g.uniform(*r)) for r in (d_mu, d_Cx, d_Cy))
        out.append(
            RunCase(
                tuple(x0),
                d_mu=m,
                d_Cx=cx,
                d_Cy=cy,
                n_steps=n_steps,
                disturbance=noise,
                seed=int(child.generate_state(1)[0]),
                label=f"random#{i}",
            )
        )
    return out


def monte_carlo_cases(
    n: int,
    seed: int,
    mu_nominal: float,
    mu_range: tuple[float, float] = (0.5, 1.0),
    dC_range: tuple[float, float] = (-0.3, 0.3),
    dx0_half_width: Sequence[float] = (1.0, 0.1, 2.0),
    pulse_half_width: Sequence[float] = (0.02, 0.02, 0.02),
    pulse_start: tuple[int, int] = (30, 80),
    pulse_length: int = 11,
    n_steps: int = 300,
) -> list[RunCase]:
    """n Monte-Carlo closed loops over the plant's mu and C, the initial state and a disturbance pulse.

    Run i draws from the i-th child of ``SeedSequence(seed)``, in this order: mu uniform in ``mu_range``
    (absolute; the case stores Delta mu = mu - ``mu_nominal``); Delta C uniform in ``dC_range``, applied to
    C_x and C_y alike as in the paper's cases; dx(0) uniform in the box |dx_i| <= ``dx0_half_width_i``; a
    pulse of the form of eq. (47), each component uniform in +-``pulse_half_width_i`` per step, starting
    at a step uniform in ``pulse_start`` (inclusive) and lasting ``pulse_length`` steps (eq. (47): 11).

    Parameters
    ----------
    n : int
        Number of runs, >= 0.
    seed : int
        Base seed, >= 0 (recorded by the caller).
    mu_nominal : float
        The nominal road friction mu of the controller's model (Table 1) (-), > 0.
    mu_range : (float, float)
        Range (low, high) of the plant's mu (-), 0 < low <= high.
    dC_range : (float, float)
        Range (low, high) of Delta C_x = Delta C_y (-), low <= high.
    dx0_half_width : 3 floats
        Half widths of the box of initial deviations (m/s, rad/s, m/s), >= 0.
    pulse_half_width : 3 floats
        Largest magnitude of each pulse component (m/s, rad/s, m/s per step), >= 0; the paper's (47) is
        (0.01, 0.01, 0.01).
    pulse_start : (int, int)
        Range of the first step of the pulse, 0 <= low <= high.
    pulse_length : int
        Steps of the pulse, >= 1.
    n_steps : int
        Closed-loop steps of T_s = 0.01 s of every run.

    Returns
    -------
    list of RunCase
        Labelled ``"mc#<i>"``, with ``disturbance`` a :class:`~drift.simulation.DisturbanceSpec` pulse
        and ``seed`` the run's own seed.

    Raises
    ------
    ValueError
        A range that is not (low, high) with low <= high, a mu range not > 0, ``mu_nominal`` <= 0, half
        widths not 3 numbers >= 0, a pulse start or length out of range, ``n`` or ``seed`` not a
        non-negative integer, or ``n_steps`` not a positive integer.
    """
    if not (np.isfinite(mu_nominal) and mu_nominal > 0):
        raise ValueError(f"mu_nominal must be > 0, got {mu_nominal!r}")
    ranges = {}
    for name, r in (("mu_range", mu_range), ("dC_range", dC_range)):
        lo, hi = finite_tuple(r, 2, name)
        if lo > hi:
            raise ValueError(f"{name} must be (low, high) with low <= high, got {r!r}")
        ranges[name] = (lo, hi)
    if ranges["mu_range"][0] <= 0:
        raise ValueError(f"mu_range must lie above 0, got {mu_range!r}")
    hw = np.asarray(finite_tuple(dx0_half_width, 3, "dx0_half_width"))
    pw = np.asarray(finite_tuple(pulse_half_width, 3, "pulse_half_width"))
    if np.any(hw < 0) or np.any(pw < 0):
        raise ValueError(f"half widths must be >= 0, got {dx0_half_width!r} and {pulse_half_width!r}")
    k0, k1 = (int(v) for v in pulse_start)
    if tuple(pulse_start) != (k0, k1) or not 0 <= k0 <= k1:
        raise ValueError(f"pulse_start must be integers (low, high) with 0 <= low <= high, got {pulse_start!r}")
    if isinstance(pulse_length, bool) or int(pulse_length) != pulse_length or pulse_length < 1:
        raise ValueError(f"pulse_length must be an integer >= 1, got {pulse_length!r}")
    out = []
    for i, child in enumerate(_children(seed, n)):
        g = np.random.default_rng(child)
        mu = float(g.uniform(*ranges["mu_range"]))
        dC = float(g.uniform(*ranges["dC_range"]))
        x0 = g.uniform(-hw, hw)
        pulse = g.uniform(-pw, pw)
        start = int(g.integers(k0, k1 + 1))
        spec = DisturbanceSpec(tuple(float(v) for v in pulse), start, start + int(pulse_length) - 1)
        out.append(
            RunCase(
                tuple(float(v) for v in x0),
                d_mu=mu - float(mu_nominal),
                d_Cx=dC,
                d_Cy=dC,
                n_steps=n_steps,
                disturbance=spec,
                seed=int(child.generate_state(1)[0]),
                label=f"mc#{i}",
            )
        )
    return out
