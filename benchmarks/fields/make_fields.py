"""Write the data files of the field suite's scenarios (deterministic; no random numbers).

- ``streak.npy``: a streak tilted 30° from the x axis (an anisotropic Gaussian, 16 along,
  2.5 across, peak 7) centred at (38, 42), and a round plume (peak 8, width 6) at (72, 72),
  on the 100 × 100 node grid, zero on the walls (``streak.toml``).
- ``theta-wind-theta.npy``: θ(x, y) for ``theta-wind.toml``: 0.04 in the south-west rising
  to 0.3 in a band across the north-east, ``0.04 + 0.26 / (1 + exp(-(x + y − 110) / 12))``.

Run from anywhere::

    python benchmarks/fields/make_fields.py
"""

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SIZE = 100
#: The streak's tilt from the x axis, degrees.
STREAK_DEGREES = 30.0


def _grid() -> tuple[np.ndarray, np.ndarray]:
    axis = np.arange(SIZE, dtype=np.float64)
    return np.meshgrid(axis, axis, indexing="ij")


def streak() -> np.ndarray:
    """The tilted streak and the round plume, shape (100, 100)."""
    x, y = _grid()
    a = np.deg2rad(STREAK_DEGREES)
    along = (x - 38.0) * np.cos(a) + (y - 42.0) * np.sin(a)
    across = -(x - 38.0) * np.sin(a) + (y - 42.0) * np.cos(a)
    z = 7.0 * np.exp(-0.5 * ((along / 16.0) ** 2 + (across / 2.5) ** 2))
    z += 8.0 * np.exp(-0.5 * ((x - 72.0) ** 2 + (y - 72.0) ** 2) / 36.0)
    z[0, :] = z[-1, :] = 0.0
    z[:, 0] = z[:, -1] = 0.0
    return z


def theta() -> np.ndarray:
    """θ(x, y) of ``theta-wind.toml``, shape (100, 100), in [0.04, 0.3]."""
    x, y = _grid()
    return 0.04 + 0.26 / (1.0 + np.exp(-(x + y - 110.0) / 12.0))


def main() -> None:
    for name, array in (("streak.npy", streak()), ("theta-wind-theta.npy", theta())):
        np.save(HERE / name, array.astype(np.float32))
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
