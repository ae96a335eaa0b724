"""Whole steps of ``dt`` from substeps, ping-ponging between two buffers.

The loop the field steppers share (:class:`~fieldseek.field.pde.FieldStepper`,
:class:`~fieldseek.field.variable.VariableStepper`): a stepper provides ``substeps``, a
``_scratch`` buffer of the grid's shape and ``substep(z, out)``; this class turns them into
``advance`` (in place) and ``advance_into`` (no copy-back).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fieldseek.field.grid import FloatArray

__all__ = ["SubstepLoop"]


class SubstepLoop:
    """``advance`` and ``advance_into`` over a stepper's ``substep`` (a mixin)."""

    substeps: int
    _scratch: Any

    def substep(self, z: FloatArray, out: FloatArray) -> FloatArray:
        """One substep from ``z`` into ``out`` (provided by the stepper)."""
        raise NotImplementedError

    def advance(self, z: FloatArray, steps: int = 1) -> FloatArray:
        """Advance ``z`` in place by ``steps`` steps of ``dt``.

        Parameters
        ----------
        z : ndarray, shape (nx, ny), C-contiguous float64
            The field; overwritten with the result.
        steps : int, optional
            Number of steps of ``dt``.

        Returns
        -------
        ndarray
            ``z`` itself.
        """
        a, b = z, self._scratch
        for _ in range(steps * self.substeps):
            self.substep(a, b)
            a, b = b, a
        if a is not z:
            np.copyto(z, a)
        return z

    def advance_into(self, z: FloatArray, spare: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Advance ``z`` by one step of ``dt``, ping-ponging with ``spare`` (no copy-back).

        Parameters
        ----------
        z : ndarray, shape (nx, ny), C-contiguous float64
            The field.
        spare : ndarray, shape (nx, ny), C-contiguous float64
            A buffer whose contents may be overwritten.

        Returns
        -------
        field : ndarray
            The array now holding the advanced field (``spare`` after an odd number of
            substeps, else ``z``).
        spare : ndarray
            The other array, free for the next call.
        """
        a, b = z, spare
        for _ in range(self.substeps):
            self.substep(a, b)
            a, b = b, a
        return a, b
