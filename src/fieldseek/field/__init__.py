"""The field: grid, PDE stepper, sources and the truth simulation, from plain parameters."""

from fieldseek.field.grid import Grid, polygon_mask, sample_bilinear
from fieldseek.field.pde import FieldStepper, make_stepper
from fieldseek.field.simulation import initial_field_from, simulate, truth_stepper_from
from fieldseek.field.sources import gaussian_sources
from fieldseek.field.stencil import stable_dt

__all__ = [
    "FieldStepper", "Grid", "gaussian_sources", "initial_field_from", "make_stepper",
    "polygon_mask", "sample_bilinear", "simulate", "stable_dt", "truth_stepper_from",
]
