"""Robots: sensors, formation geometry and control, first-order dynamics."""

from fieldseek.robots.dynamics import FirstOrderDynamics, limit_speed, step_positions
from fieldseek.robots.faults import SensorFaults, burst_chain
from fieldseek.robots.formation import (
    MIN_ROBOTS,
    FormationController,
    formation_centre,
    formation_offsets,
    reform_offsets,
    shape_error,
)
from fieldseek.robots.sensors import (
    SensorModel,
    camera_patch,
    footprint_mean,
    footprint_variance,
    measure,
    measure_footprint,
)

__all__ = [
    "MIN_ROBOTS",
    "FirstOrderDynamics",
    "FormationController",
    "SensorFaults",
    "SensorModel",
    "burst_chain",
    "camera_patch",
    "formation_centre",
    "footprint_mean",
    "footprint_variance",
    "formation_offsets",
    "limit_speed",
    "measure",
    "measure_footprint",
    "reform_offsets",
    "shape_error",
    "step_positions",
]
