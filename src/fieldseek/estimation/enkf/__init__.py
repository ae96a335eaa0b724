"""The ``enkf`` mapper: a shape-free ensemble Kalman filter over the grid.

Modules: ``mapper`` (the method and its state), ``kernels`` (its compiled kernels).
"""

from fieldseek.estimation.enkf.mapper import EnKFMapper, EnKFState

__all__ = ["EnKFMapper", "EnKFState"]
