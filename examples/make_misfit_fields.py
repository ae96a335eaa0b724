"""Write the initial fields of the ``misfit-*.toml`` examples: shapes no Gaussian plume fits.

Each is a 100 x 100 array on the node grid of its TOML (spacing 1, nodes at 0..99), with the
walls set to zero (Dirichlet). Deterministic: no random numbers. The ``plume`` mapper must not
be worse than the paper's reconstruction on them (``tests/estimation/plume/test_misfit.py``
and ``benchmarks/reconstruction.py``). Run from anywhere::

    python examples/make_misfit_fields.py

- ``misfit-ring.npy``: a ring, peak 6 on a circle of radius 14 about (60, 58), Gaussian
  across it (standard deviation 3.5): its maximum is a curve and its centre a hollow.
- ``misfit-crescent.npy``: the half of a ring (radius 15, across 4, peak 7) about (38, 62)
  facing +x, and a Gaussian plume (peak 8, width 5) at (76, 26) that the model does fit.
- ``misfit-plateau.npy``: a plateau ``4 exp(-(r / 15)^6)`` about (34, 66) and a Gaussian
  plume (peak 10, width 6) at (72, 30).
- ``misfit-streak.npy``: a streak along the wind of ``misfit-streak.toml`` ([0.1, 0.05]):
  an anisotropic Gaussian (18 along, 3 across, peak 7) centred at (36, 44), and a Gaussian
  plume (peak 8, width 6) at (70, 74).
"""

from pathlib import Path

import numpy as np

SIZE = 100


def _grid() -> tuple[np.ndarray, np.ndarray]:
    axis = np.arange(SIZE, dtype=np.float64)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    return x, y


def _gaussian(x: np.ndarray, y: np.ndarray, centre: tuple[float, float], peak: float,
              width: float) -> np.ndarray:
    return peak * np.exp(-0.5 * ((x - centre[0]) ** 2 + (y - centre[1]) ** 2) / width**2)


def _arc(x: np.ndarray, y: np.ndarray, centre: tuple[float, float], radius: float,
         across: float, peak: float) -> np.ndarray:
    r = np.hypot(x - centre[0], y - centre[1])
    return peak * np.exp(-0.5 * ((r - radius) / across) ** 2)


def ring() -> np.ndarray:
    """The ring field, shape (SIZE, SIZE)."""
    x, y = _grid()
    return _arc(x, y, (60.0, 58.0), 14.0, 3.5, 6.0)


def crescent() -> np.ndarray:
    """The half ring and a Gaussian plume, shape (SIZE, SIZE)."""
    x, y = _grid()
    centre = (38.0, 62.0)
    facing = np.clip((x - centre[0]) / np.maximum(np.hypot(x - centre[0], y - centre[1]),
                                                  1e-9), 0.0, 1.0)
    half = _arc(x, y, centre, 15.0, 4.0, 7.0) * facing
    return half + _gaussian(x, y, (76.0, 26.0), 8.0, 5.0)


def plateau() -> np.ndarray:
    """The plateau and a Gaussian plume, shape (SIZE, SIZE)."""
    x, y = _grid()
    r = np.hypot(x - 34.0, y - 66.0)
    return 4.0 * np.exp(-((r / 15.0) ** 6)) + _gaussian(x, y, (72.0, 30.0), 10.0, 6.0)


def streak() -> np.ndarray:
    """The streak along the wind and a Gaussian plume, shape (SIZE, SIZE)."""
    x, y = _grid()
    angle = np.arctan2(0.05, 0.1)
    dx, dy = x - 36.0, y - 44.0
    along = dx * np.cos(angle) + dy * np.sin(angle)
    across = -dx * np.sin(angle) + dy * np.cos(angle)
    z = 7.0 * np.exp(-0.5 * ((along / 18.0) ** 2 + (across / 3.0) ** 2))
    return z + _gaussian(x, y, (70.0, 74.0), 8.0, 6.0)


def _walls_zero(z: np.ndarray) -> np.ndarray:
    z[0, :] = z[-1, :] = 0.0
    z[:, 0] = z[:, -1] = 0.0
    return z


FIELDS = {"ring": ring, "crescent": crescent, "plateau": plateau, "streak": streak}

if __name__ == "__main__":
    here = Path(__file__).resolve().parent
    for name, make in FIELDS.items():
        out = here / f"misfit-{name}.npy"
        np.save(out, _walls_zero(make()))
        print(f"wrote {out}")
