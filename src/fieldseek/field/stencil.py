"""The schemes of the stepper as 3×3 interior stencils, and their stability limits.

Each explicit scheme of :mod:`fieldseek.field.pde` is, in the interior, a constant 9-point
stencil built from the dimensionless coefficients of one substep (:class:`Coefficients`). This
module builds those stencils (:func:`interior_stencil`), resolves ``"auto"``
(:func:`resolve_scheme`) and finds the largest stable time step (:func:`stable_dt`): the
positivity bound for upwind, a bisection on the von Neumann amplification factor otherwise.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from fieldseek.field.grid import FloatArray

SCHEMES = ("auto", "upwind", "central", "lax-wendroff")

#: Largest cell Péclet number (of the effective diffusion) for which "auto" picks Lax–Wendroff.
AUTO_PECLET_LIMIT = 2.0
#: Relative rounding slack of stencil weights.
_ROUNDING = 1e-12
#: Wavenumbers per axis of the von Neumann stability scan.
_VON_NEUMANN_SAMPLES = 48


@dataclass(frozen=True)
class Coefficients:
    """Physical coefficients of one substep, in grid units (all dimensionless).

    Attributes
    ----------
    d : float
        Diffusion number ``θ dt / Δ²``.
    cx, cy : float
        Courant numbers ``v_x dt / Δ``, ``v_y dt / Δ``.
    scheme : str
        Resolved scheme: "upwind", "central" or "lax-wendroff".
    """

    d: float
    cx: float
    cy: float
    scheme: str


def resolve_scheme(scheme: str, diffusion: float, advection: FloatArray, spacing: float,
                   dt: float) -> str:
    """Resolve ``"auto"`` to a concrete scheme (see the module docstring).

    Parameters
    ----------
    scheme : str
        One of :data:`SCHEMES`.
    diffusion : float
        θ, domain units² per unit time.
    advection : ndarray, shape (2,)
        Wind velocity v, domain units per unit time.
    spacing : float
        Δ, domain units.
    dt : float
        Time step, time units.

    Returns
    -------
    str
        "upwind", "central" or "lax-wendroff".
    """
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; expected one of {', '.join(SCHEMES)}")
    if scheme != "auto":
        return scheme
    speed = float(np.hypot(*advection))
    if speed == 0.0:
        return "lax-wendroff"
    effective = diffusion + speed * speed * dt / 2.0
    return "lax-wendroff" if speed * spacing / effective <= AUTO_PECLET_LIMIT else "upwind"


def interior_stencil(c: Coefficients) -> FloatArray:
    """The 3×3 interior stencil of one substep.

    Parameters
    ----------
    c : Coefficients
        Substep coefficients.

    Returns
    -------
    ndarray, shape (3, 3)
        ``w[a+1, b+1]`` multiplies ``z[i+a, j+b]`` in ``z_new[i, j]``.
    """
    w = np.zeros((3, 3))
    w[1, 1] = 1.0 - 4.0 * c.d
    for axis, courant in ((0, c.cx), (1, c.cy)):
        minus = [0, 0]
        minus[axis] = -1
        plus = [0, 0]
        plus[axis] = 1
        if c.scheme == "upwind":
            lo, hi = max(courant, 0.0), max(-courant, 0.0)
            w[1, 1] -= lo + hi
            w[1 + minus[0], 1 + minus[1]] += c.d + lo
            w[1 + plus[0], 1 + plus[1]] += c.d + hi
        else:
            extra = courant * courant / 2.0 if c.scheme == "lax-wendroff" else 0.0
            w[1, 1] -= 2.0 * extra
            w[1 + minus[0], 1 + minus[1]] += c.d + courant / 2.0 + extra
            w[1 + plus[0], 1 + plus[1]] += c.d - courant / 2.0 + extra
    if c.scheme == "upwind" and -_ROUNDING < w[1, 1] < 0.0:
        w[1, 1] = 0.0  # at exactly the positivity limit, rounding must not make it negative
    if c.scheme == "lax-wendroff":
        cross = c.cx * c.cy / 4.0
        w[2, 2] += cross
        w[0, 0] += cross
        w[2, 0] -= cross
        w[0, 2] -= cross
    return w


def amplification_max(c: Coefficients) -> float:
    """Largest von Neumann amplification factor ``max |g(k)|`` of the interior stencil."""
    w = interior_stencil(c)
    k = np.linspace(0.0, 2.0 * np.pi, _VON_NEUMANN_SAMPLES, endpoint=False)
    kx, ky = np.meshgrid(k, k, indexing="ij")
    g = np.zeros_like(kx, dtype=np.complex128)
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            g += w[a + 1, b + 1] * np.exp(1j * (a * kx + b * ky))
    return float(np.abs(g).max())


def coefficients(diffusion: float, advection: FloatArray, spacing: float, dt: float,
                 scheme: str) -> Coefficients:
    """Dimensionless coefficients of one step of length ``dt``.

    Parameters
    ----------
    diffusion : float
        θ, domain units² per unit time.
    advection : ndarray, shape (2,)
        Wind velocity v, domain units per unit time.
    spacing : float
        Δ, domain units.
    dt : float
        Step length, time units.
    scheme : str
        A resolved scheme name.

    Returns
    -------
    Coefficients
        ``d = θ dt / Δ²`` and the Courant numbers.
    """
    return Coefficients(
        d=diffusion * dt / spacing**2,
        cx=float(advection[0]) * dt / spacing,
        cy=float(advection[1]) * dt / spacing,
        scheme=scheme,
    )


def stable_dt(diffusion: float, advection: FloatArray, spacing: float, scheme: str) -> float:
    """Largest stable time step of an explicit scheme.

    For ``"upwind"`` this is the positivity bound ``1 / (4θ/Δ² + (|v_x|+|v_y|)/Δ)``, under which
    every stencil weight is non-negative (maximum principle). For the other schemes it is found
    by bisection on the von Neumann amplification factor of the interior stencil.

    Parameters
    ----------
    diffusion : float
        θ ≥ 0, domain units² per unit time.
    advection : ndarray, shape (2,)
        v, domain units per unit time.
    spacing : float
        Δ > 0, domain units.
    scheme : str
        A resolved scheme ("upwind", "central", "lax-wendroff").

    Returns
    -------
    float
        The limit, time units (``inf`` when there is nothing to step).
    """
    adv = np.asarray(advection, dtype=np.float64).reshape(2)
    return _stable_dt(float(diffusion), float(adv[0]), float(adv[1]), float(spacing), scheme)


@functools.lru_cache(maxsize=256)
def _stable_dt(diffusion: float, vx: float, vy: float, spacing: float, scheme: str) -> float:
    # Cached: the bisection costs ~50 ms and every episode of a study asks the same question.
    advection = np.array([vx, vy])
    adv = np.abs(np.asarray(advection, dtype=np.float64))
    rate = 4.0 * diffusion / spacing**2 + float(adv.sum()) / spacing
    if rate == 0.0:
        return math.inf
    upwind_limit = 1.0 / rate
    if scheme == "upwind":
        return upwind_limit
    if scheme == "central" and diffusion == 0.0:
        return 0.0  # forward Euler with central advection and no diffusion always grows
    # The diffusion part alone limits dt to Δ²/(4θ); a Courant number above 1 is never stable.
    bounds = [spacing**2 / (4.0 * diffusion) if diffusion > 0.0 else math.inf,
              spacing / float(adv.max()) if adv.max() > 0.0 else math.inf]
    lo, hi = 0.0, 2.0 * min(bounds)
    if amplification_max(coefficients(diffusion, advection, spacing, upwind_limit * 1e-6,
                                       scheme)) > 1.0 + 1e-12:
        return 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        c = coefficients(diffusion, advection, spacing, mid, scheme)
        if amplification_max(c) <= 1.0 + 1e-12:
            lo = mid
        else:
            hi = mid
    return lo
