"""What the readings that left the fit window still say: a quadratic in the parameters.

The ``plume`` mapper fits only the last ``fit_window`` readings (:mod:`.fit`); a reading
leaving that window is not forgotten but *marginalised*: linearised at the parameters of the
moment, its squared residual becomes a quadratic of the parameter vector (the order of
:meth:`~.fit.Model.vector`: every source row, then log θ, v_x, v_y), added to those of the
readings that left before. In information form about a centre μ (the estimate when the last
readings were folded in), with ``e = θ − μ``::

    Q(θ) = eᵀ H e − 2 gᵀ e + c,     (concentration units², unwhitened)

H = Σ JᵀWJ, g and c accumulated from the leaving readings' Jacobian J, residuals r and
weights W. The fit adds ``Q / σ²`` to its χ² and ``H / σ²`` to its normal matrix, so a source
the team left long ago keeps what its readings determined, while a step costs what the window
costs, whatever the step index.

Structure: a new source enters with no information (zero rows of H); a dropped source is
conditioned on its amplitudes being zero (the prediction is linear in A and R, so this is
exact given the rest), and a parameter held (v on a calm axis, R of a plume) is simply
evaluated at its held value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fieldseek.estimation.plume.model import PARAMS_PER_SOURCE
from fieldseek.field.grid import FloatArray

__all__ = ["Prior"]

#: Columns of A and R in a source row (the amplitudes a dropped source is conditioned on).
AMPLITUDE_COLUMNS = (3, 4)


@dataclass
class Prior:
    """The marginalised readings' quadratic ``Q(θ) = eᵀHe − 2gᵀe + c``, ``e = θ − μ``.

    Attributes
    ----------
    info : ndarray, shape (P, P)
        H, concentration² per parameter unit² (P = 5 S + 3).
    grad : ndarray, shape (P,)
        g, concentration² per parameter unit.
    const : float
        c = Q(μ), concentration units².
    centre : ndarray, shape (P,)
        μ, in the units of the parameter vector.
    count : float
        Readings folded in (their weights summed).
    """

    info: FloatArray
    grad: FloatArray
    const: float
    centre: FloatArray
    count: float = 0.0

    @classmethod
    def empty(cls, size: int) -> Prior:
        """No information about ``size`` parameters.

        Parameters
        ----------
        size : int
            Length P of the parameter vector.

        Returns
        -------
        Prior
            H = 0, g = 0, c = 0, μ = 0.
        """
        return cls(np.zeros((size, size)), np.zeros(size), 0.0, np.zeros(size))

    def copy(self) -> Prior:
        """A deep copy.

        Returns
        -------
        Prior
            Owning its arrays.
        """
        return Prior(self.info.copy(), self.grad.copy(), self.const, self.centre.copy(),
                     self.count)

    @property
    def size(self) -> int:
        """Length P of the parameter vector it is about."""
        return int(self.grad.shape[0])

    def value(self, vec: FloatArray) -> float:
        """Q at the parameter vector ``vec``, concentration units².

        Parameters
        ----------
        vec : ndarray, shape (P,)
            Parameters, ordered as :meth:`~.fit.Model.vector`.

        Returns
        -------
        float
            ``eᵀHe − 2gᵀe + c``, never below 0.
        """
        e = vec - self.centre
        return max(float(e @ self.info @ e - 2.0 * self.grad @ e) + self.const, 0.0)

    def descent(self, vec: FloatArray) -> FloatArray:
        """``−∇Q / 2 = g − H e`` at ``vec``, shape (P,).

        Parameters
        ----------
        vec : ndarray, shape (P,)
            Parameters, ordered as :meth:`~.fit.Model.vector`.

        Returns
        -------
        ndarray, shape (P,)
            Concentration² per parameter unit.
        """
        return np.asarray(self.grad - self.info @ (vec - self.centre))

    def recentre(self, vec: FloatArray) -> None:
        """Express Q about ``vec`` instead of μ (the same function), in place.

        Parameters
        ----------
        vec : ndarray, shape (P,)
            The new centre.
        """
        d = vec - self.centre
        self.const = self.value(vec)
        self.grad = self.grad - self.info @ d
        self.centre = vec.copy()

    def fold(self, vec: FloatArray, jac: FloatArray, resid: FloatArray,
             weights: FloatArray) -> None:
        """Add readings linearised at ``vec``: ``Σ w (r − J (θ − vec))²``, in place.

        Parameters
        ----------
        vec : ndarray, shape (P,)
            The parameters they were linearised at (becomes the centre).
        jac : ndarray, shape (m, P)
            Their predictions' Jacobian there.
        resid : ndarray, shape (m,)
            Value − offset − prediction there, concentration units.
        weights : ndarray, shape (m,)
            Readings each row stands for.
        """
        self.recentre(vec)
        wj = jac * weights[:, None]
        self.info += jac.T @ wj
        self.grad += wj.T @ resid
        self.const += float(resid @ (weights * resid))
        self.count += float(weights.sum())

    def add_source(self, row: FloatArray) -> None:
        """Make room for a source appended after the others (no information about it).

        Parameters
        ----------
        row : ndarray, shape (5,)
            Its parameters (the centre's entries for it).
        """
        n = self.size - 3
        keep = np.r_[np.arange(n), np.arange(n + PARAMS_PER_SOURCE,
                                             self.size + PARAMS_PER_SOURCE)]
        size = self.size + PARAMS_PER_SOURCE
        info, grad, centre = np.zeros((size, size)), np.zeros(size), np.zeros(size)
        info[np.ix_(keep, keep)] = self.info
        grad[keep], centre[keep] = self.grad, self.centre
        centre[n: n + PARAMS_PER_SOURCE] = row
        self.info, self.grad, self.centre = info, grad, centre

    def drop_source(self, s: int, row: FloatArray) -> None:
        """Remove source ``s``, conditioned on its amplitudes being zero, in place.

        Parameters
        ----------
        s : int
            Its index.
        row : ndarray, shape (5,)
            Its current parameters (A and R are taken as zero).
        """
        base = PARAMS_PER_SOURCE * s
        gone = np.arange(base, base + PARAMS_PER_SOURCE)
        keep = np.setdiff1d(np.arange(self.size), gone)
        held = np.asarray(row, dtype=np.float64).copy()
        held[list(AMPLITUDE_COLUMNS)] = 0.0
        e_y = held - self.centre[gone]
        h_xy = self.info[np.ix_(keep, gone)]
        self.const = max(self.const + float(e_y @ self.info[np.ix_(gone, gone)] @ e_y)
                         - 2.0 * float(self.grad[gone] @ e_y), 0.0)
        self.grad = self.grad[keep] - h_xy @ e_y
        self.info = self.info[np.ix_(keep, keep)]
        self.centre = self.centre[keep]
