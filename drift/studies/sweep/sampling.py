"""Seeded random runs of a sweep: run i draws from the i-th child of ``SeedSequence(seed).spawn(n)``, so it does not
depend on how many runs are drawn or in which order they run. ``n`` and ``seed`` are integers >= 0 and ranges (low,
high) with low <= high (else ValueError); steps are of T_s = 0.01 s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...control.validation import finite_tuple
from ...simulation import DisturbanceSpec
from .cases import RunCase

__all__ = ["random_cases", "monte_carlo_cases"]


def _children(seed: int, n: int) -> list[np.random.SeedSequence]:
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if int(n) != n or n < 0:
        raise ValueError(f"number of draws must be a non-negative integer, got {n!r}")
    return np.random.SeedSequence(int(seed)).spawn(int(n))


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
    """n cases with dx0, Delta mu, Delta C_x and Delta C_y uniform in the given ranges, labelled ``"random#<i>"``.

    Parameters
    ----------
    n, seed : int
    dx0_half_width : 3 floats (m/s, rad/s, m/s)
    d_mu, d_Cx, d_Cy : (float, float)
    n_steps : int
    noise_std : 3 floats (m/s, rad/s, m/s)
        Standard deviation of the white state noise per step, >= 0.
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
    """n closed loops over the plant's mu and C, the initial state and a disturbance pulse, labelled ``"mc#<i>"``.

    Run i draws, in this order: mu in ``mu_range`` (stored as Delta mu), Delta C in ``dC_range`` applied to C_x and C_y
    alike, dx(0) in the box ``dx0_half_width``, and a pulse of the form of (47) in +-``pulse_half_width`` starting at a
    step in ``pulse_start``, all uniform.

    Parameters
    ----------
    n, seed : int
    mu_nominal : float
        mu of the controller's model (-), > 0.
    mu_range, dC_range : (float, float)
        Ranges of the plant's mu (> 0) and of Delta C_x = Delta C_y (-).
    dx0_half_width, pulse_half_width : 3 floats (m/s, rad/s, m/s)
        >= 0; the pulse of (47) is 0.01.
    pulse_start : (int, int)
        Inclusive, 0 <= low <= high.
    pulse_length : int
        >= 1; (47) has 11.
    n_steps : int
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
