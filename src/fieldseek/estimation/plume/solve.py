"""Small dense solves of the ``plume`` fit without the BLAS thread pool.

The fit's normal matrices are at most ``5 S + 3`` square (43 for eight sources):
``numpy.linalg`` on them costs more in LAPACK's dispatch, and in OpenBLAS waking its threads
(2-3 times slower with eight sources on a loaded machine, issue 22), than in arithmetic.
:func:`solve_small` is Gaussian elimination with partial pivoting compiled by numba;
:func:`solve_reference` is the same in readable numpy (a test holds them equal).
"""

from __future__ import annotations

import numba
import numpy as np

from fieldseek.field.grid import FloatArray

__all__ = ["SingularError", "solve_reference", "solve_small"]


class SingularError(ArithmeticError):
    """The matrix has a zero (or non-finite) pivot."""


@numba.njit(cache=True)
def _eliminate(a: FloatArray, b: FloatArray) -> bool:
    # In place: a becomes its LU factors (row-pivoted), b the solution; False if singular.
    n = a.shape[0]
    m = b.shape[1]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big, p = abs(a[i, k]), i
        if not big > 0.0 or not np.isfinite(big):
            return False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            for j in range(m):
                b[k, j], b[p, j] = b[p, j], b[k, j]
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] * inv
            if f == 0.0:
                continue
            for j in range(k + 1, n):
                a[i, j] -= f * a[k, j]
            for j in range(m):
                b[i, j] -= f * b[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(m):
            acc = b[k, j]
            for i in range(k + 1, n):
                acc -= a[k, i] * b[i, j]
            b[k, j] = acc / a[k, k]
    return True


def solve_small(a: FloatArray, b: FloatArray) -> FloatArray:
    """Solve ``a x = b`` for a small dense ``a`` (compiled, single-threaded).

    Parameters
    ----------
    a : ndarray, shape (n, n)
        The matrix (not modified).
    b : ndarray, shape (n,) or (n, m)
        Right-hand side(s).

    Returns
    -------
    ndarray, shape of ``b``
        The solution.

    Raises
    ------
    SingularError
        When a pivot is zero or not finite.
    """
    rhs = np.array(b, dtype=np.float64, copy=True)
    vector = rhs.ndim == 1
    rhs2 = rhs.reshape(rhs.shape[0], -1)
    if not _eliminate(np.array(a, dtype=np.float64, copy=True), rhs2):
        raise SingularError("singular matrix")
    return rhs2[:, 0].copy() if vector else rhs2


def solve_reference(a: FloatArray, b: FloatArray) -> FloatArray:
    """The readable path of :func:`solve_small`: the same elimination in numpy.

    Parameters
    ----------
    a : ndarray, shape (n, n)
        The matrix.
    b : ndarray, shape (n,) or (n, m)
        Right-hand side(s).

    Returns
    -------
    ndarray, shape of ``b``
        The solution.

    Raises
    ------
    SingularError
        When a pivot is zero or not finite.
    """
    a = np.array(a, dtype=np.float64, copy=True)
    x = np.array(b, dtype=np.float64, copy=True).reshape(a.shape[0], -1)
    n = a.shape[0]
    for k in range(n):
        p = k + int(np.argmax(np.abs(a[k:, k])))
        if not (abs(a[p, k]) > 0.0 and np.isfinite(a[p, k])):
            raise SingularError("singular matrix")
        a[[k, p]], x[[k, p]] = a[[p, k]], x[[p, k]]
        f = a[k + 1:, k] / a[k, k]
        a[k + 1:, k + 1:] -= np.outer(f, a[k, k + 1:])
        x[k + 1:] -= np.outer(f, x[k])
    for k in range(n - 1, -1, -1):
        x[k] = (x[k] - a[k, k + 1:] @ x[k + 1:]) / a[k, k]
    return x[:, 0].copy() if np.ndim(b) == 1 else x
