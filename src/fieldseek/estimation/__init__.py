"""Estimation: the cooperative Kalman filter and the field reconstruction methods (mappers)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from fieldseek.estimation.kalman import (
    STATE_DIM,
    CooperativeKF,
    KFState,
    init,
    predict,
    recentre,
    update,
)

if TYPE_CHECKING:
    from fieldseek.estimation.mapper import MapperFactory

__all__ = ["STATE_DIM", "CooperativeKF", "KFState", "builtin_mappers", "init", "predict",
           "recentre", "update"]


def builtin_mappers() -> dict[str, MapperFactory]:
    """The built-in reconstruction methods by name (``estimation.method``)."""
    from fieldseek.estimation.enkf.mapper import enkf_factory
    from fieldseek.estimation.paper.mapper import paper_factory
    from fieldseek.estimation.plume.mapper import plume_factory

    return {"paper": paper_factory, "plume": plume_factory, "enkf": enkf_factory}
