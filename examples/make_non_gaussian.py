"""Write ``non-gaussian.npy``: a 100 x 100 initial field that no Gaussian-plume model describes.

Two plumes on the node grid of ``non-gaussian.toml`` (spacing 1, nodes at 0..99):

- an elongated plume: an anisotropic Gaussian, standard deviations 16 along and 4 across its
  axis, rotated 35 degrees from x, peak 8, centred at (32, 62);
- a flat-topped plume: a super-Gaussian disc ``6 exp(-(r / 12)^8)`` centred at (70, 30),
  flat at 6 out to r of about 10, then falling to zero within a few units.

The walls are set to zero (the scenario's Dirichlet boundary). Deterministic: no random
numbers. Run from anywhere::

    python examples/make_non_gaussian.py
"""

from pathlib import Path

import numpy as np

SIZE = 100
ELONGATED = {"centre": (32.0, 62.0), "along": 16.0, "across": 4.0, "angle_deg": 35.0,
             "peak": 8.0}
FLAT_TOP = {"centre": (70.0, 30.0), "radius": 12.0, "order": 8, "peak": 6.0}


def make_field() -> np.ndarray:
    """The initial field, shape (SIZE, SIZE), indexed [i, j] for the point (x_i, y_j)."""
    x, y = np.meshgrid(np.arange(SIZE, dtype=np.float64), np.arange(SIZE, dtype=np.float64),
                       indexing="ij")
    e = ELONGATED
    angle = np.deg2rad(e["angle_deg"])
    dx, dy = x - e["centre"][0], y - e["centre"][1]
    u = dx * np.cos(angle) + dy * np.sin(angle)
    w = -dx * np.sin(angle) + dy * np.cos(angle)
    z = e["peak"] * np.exp(-0.5 * ((u / e["along"]) ** 2 + (w / e["across"]) ** 2))
    f = FLAT_TOP
    r = np.hypot(x - f["centre"][0], y - f["centre"][1])
    z += f["peak"] * np.exp(-((r / f["radius"]) ** f["order"]))
    z[0, :] = z[-1, :] = 0.0
    z[:, 0] = z[:, -1] = 0.0
    return z


if __name__ == "__main__":
    out = Path(__file__).resolve().parent / "non-gaussian.npy"
    np.save(out, make_field())
    print(f"wrote {out}")
