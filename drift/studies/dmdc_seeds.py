"""How the DMDc model of Section 4.2 depends on its random data: the validation RMSE (42) over many seeds.

The paper fits one model from one random data set.  :func:`seed_study` repeats
the paper's data recipe (:func:`drift.scenarios.paper_koopman_data`) over
seeds, truncation ranks and input modes, and reports the RMSE of the
validation of Fig. 11 for each.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..koopman.dmdc import fit_dmdc_ranks, true_trajectory, validate_trajectory
from ..scenarios import DMDC_VALIDATION_DX0, DMDC_VALIDATION_STEPS, paper_koopman_data
from ..vehicle.transformed import TransformedSystem

__all__ = ["seed_study"]


def seed_study(
    system: TransformedSystem,
    seeds: Sequence[int],
    ranks: Sequence[int] = (3, 5),
    input_modes: Sequence[str] = ("per_step", "per_trajectory"),
    normalize: bool = False,
) -> dict[str, dict[int, np.ndarray]]:
    """Validation RMSE (42) (%) of the paper's data recipe over several seeds, Fig. 11.

    The validation trajectory of (15) is computed once and the ranks of one
    data set share its SVD (:func:`~drift.koopman.dmdc.fit_dmdc_ranks`); the
    values equal those of :func:`~drift.koopman.dmdc.validate` and
    :func:`~drift.koopman.dmdc.fit_dmdc` called one by one.

    Parameters
    ----------
    system : TransformedSystem
        The system sampled (the reference (43) in the paper).
    seeds : sequence of int
        Seeds of the data (:func:`drift.scenarios.paper_koopman_data`).
    ranks : sequence of int
        DMDc truncations p~ fitted to each data set.
    input_modes : sequence of str
        Input modes of the data (:data:`~drift.koopman.dmdc.INPUT_MODES`).
    normalize : bool
        Row-normalize Psi_D before the SVD (see :func:`~drift.koopman.dmdc.fit_dmdc`).

    Returns
    -------
    dict
        ``{input_mode: {rank: ndarray of the RMSE (%) per seed}}``.
    """
    du = (0.0, 0.0)
    x_true = true_trajectory(system, DMDC_VALIDATION_DX0, DMDC_VALIDATION_STEPS, du)
    out: dict[str, dict[int, np.ndarray]] = {}
    for mode in input_modes:
        out[mode] = {r: np.empty(len(seeds)) for r in ranks}
        for i, seed in enumerate(seeds):
            data = paper_koopman_data(system, seed=int(seed), input_mode=mode)
            models = fit_dmdc_ranks(data.X, data.Xp, data.U, ranks, normalize=normalize)
            for r in ranks:
                out[mode][r][i] = validate_trajectory(x_true, models[r], du).rmse_percent
    return out
