"""The field: grid, PDE stepper, sources and the truth simulation."""

from fieldseek.field.grid import Grid, polygon_mask, sample_bilinear
from fieldseek.field.pde import FieldStepper, make_stepper
from fieldseek.field.simulation import initial_field, make_truth_stepper, simulate_field
from fieldseek.field.sources import gaussian_sources
from fieldseek.field.stencil import stable_dt

__all__ = [
    "FieldStepper", "Grid", "gaussian_sources", "initial_field", "make_stepper",
    "make_truth_stepper", "polygon_mask", "sample_bilinear", "simulate_field", "stable_dt",
]
