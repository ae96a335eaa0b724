"""Estimation: the cooperative Kalman filter and the field reconstruction methods (mappers)."""

from __future__ import annotations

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
