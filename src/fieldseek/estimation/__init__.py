"""Estimation: the cooperative Kalman filter (and, later, field reconstruction)."""

from fieldseek.estimation.kalman import (
    STATE_DIM,
    CooperativeKF,
    KFState,
    init,
    predict,
    recentre,
    update,
)

__all__ = ["STATE_DIM", "CooperativeKF", "KFState", "init", "predict", "recentre", "update"]
