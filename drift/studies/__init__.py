"""Studies of the paper's claims and beyond, one module each, imported by the notebook that runs it. Only the sweep's
entry points are imported here: every module this package imports enters the code version of every cached sweep run.
"""

from .sweep import RunCase, SuccessCriterion, run_sweep

__all__ = ["RunCase", "SuccessCriterion", "run_sweep"]
