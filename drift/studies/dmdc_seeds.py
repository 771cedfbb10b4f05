"""How the DMDc model of Section 4.2 depends on its random data: the validation RMSE (42) of the paper's data recipe
over seeds, truncation ranks and input modes (notebook 06).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..koopman.dmdc import fit_dmdc_ranks, true_trajectory, validate_trajectory
from ..scenarios import paper_koopman_data
from ..scenarios.paper import DMDC_VALIDATION_DX0, DMDC_VALIDATION_STEPS
from ..vehicle.transformed import TransformedSystem

__all__ = ["seed_study"]


def seed_study(
    system: TransformedSystem,
    seeds: Sequence[int],
    ranks: Sequence[int] = (3, 5),
    input_modes: Sequence[str] = ("per_step", "per_trajectory"),
    normalize: bool = False,
) -> dict[str, dict[int, np.ndarray]]:
    """Validation RMSE (42) (%) of Fig. 11 as ``{input_mode: {rank: ndarray over the seeds}}``, equal to those of
    :func:`~drift.koopman.dmdc.fit_dmdc` and :func:`~drift.koopman.dmdc.validate` one by one.

    Parameters
    ----------
    system : TransformedSystem
        The system sampled ((43) in the paper).
    seeds : sequence of int
    ranks : sequence of int
        DMDc truncations p~.
    input_modes : sequence of str
        Of :data:`~drift.koopman.dmdc.INPUT_MODES`.
    normalize : bool
        Row-normalize Psi_D before the SVD.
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
