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
    from fieldseek.estimation.paper import paper_factory

    found: dict[str, MapperFactory] = {"paper": paper_factory}
    try:
        from fieldseek.estimation.plume import plume_factory
    except ImportError:  # pragma: no cover - while the method is being built
        pass
    else:
        found["plume"] = plume_factory
    try:
        from fieldseek.estimation.enkf import enkf_factory
    except ImportError:  # pragma: no cover
        pass
    else:
        found["enkf"] = enkf_factory
    return found
