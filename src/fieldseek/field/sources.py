"""Point sources of the field: Gaussian initial plumes and their continuous emission."""

from __future__ import annotations

import numpy as np

from fieldseek.field.grid import FloatArray, Grid

#: Beyond this many standard deviations a Gaussian is taken as zero (e^-32 ≈ 1e-14).
GAUSSIAN_CUTOFF_SIGMAS = 8.0


def gaussian_sources(
    grid: Grid,
    positions: FloatArray,
    amplitudes: FloatArray,
    widths: FloatArray,
) -> FloatArray:
    """Sum of isotropic Gaussian plumes on the grid nodes.

    ``z(r) = Σ_s A_s exp(-|r - p_s|² / (2 w_s²))``, evaluated per source on the bounding box
    of ``GAUSSIAN_CUTOFF_SIGMAS`` widths around it (separable, so no full-grid pass per source
    beyond that box).

    Parameters
    ----------
    grid : Grid
        The node grid.
    positions : ndarray, shape (S, 2)
        Source centres ``[x, y]``, domain units.
    amplitudes : ndarray, shape (S,)
        Peak values A_s, concentration units.
    widths : ndarray, shape (S,)
        Standard deviations w_s, domain units (> 0).

    Returns
    -------
    ndarray, shape (nx, ny)
        The summed field.
    """
    z = np.zeros(grid.shape, dtype=np.float64)
    x, y = grid.coordinates()
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    for p, a, w in zip(pos, np.ravel(amplitudes), np.ravel(widths), strict=True):
        reach = GAUSSIAN_CUTOFF_SIGMAS * w
        i0, i1 = np.searchsorted(x, [p[0] - reach, p[0] + reach])
        j0, j1 = np.searchsorted(y, [p[1] - reach, p[1] + reach])
        gx = np.exp(-((x[i0:i1] - p[0]) ** 2) / (2.0 * w * w))
        gy = np.exp(-((y[j0:j1] - p[1]) ** 2) / (2.0 * w * w))
        z[i0:i1, j0:j1] += a * np.outer(gx, gy)
    return z


def emission_field(
    grid: Grid,
    positions: FloatArray,
    rates: FloatArray,
    widths: FloatArray,
) -> FloatArray | None:
    """Source term of continuous release, or None when no source emits.

    Each source releases ``rate · exp(-|r - p|² / (2 w²))`` per unit time: the shape of its
    initial plume with peak ``rate`` (concentration units per unit time).

    Parameters
    ----------
    grid : Grid
        The node grid.
    positions : ndarray, shape (S, 2)
        Source centres, domain units.
    rates : ndarray, shape (S,)
        Peak release rates, concentration per unit time (0 for no release).
    widths : ndarray, shape (S,)
        Standard deviations, domain units.

    Returns
    -------
    ndarray, shape (nx, ny), or None
        The source term, None when every rate is zero.
    """
    rates = np.ravel(np.asarray(rates, dtype=np.float64))
    if not np.any(rates != 0.0):
        return None
    return gaussian_sources(grid, positions, rates, widths)
