"""Statistics over seeds: means with Student-t confidence intervals and paired tests."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

#: Confidence level of the reported intervals.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Summary:
    """Mean, standard deviation and t-interval of a sample.

    Attributes
    ----------
    n : int
        Sample size (finite values only).
    mean, std : float
        Sample mean and standard deviation (ddof = 1; 0 for n = 1).
    ci95 : tuple of float
        Two-sided ``CONFIDENCE`` interval of the mean (the mean itself for n = 1).
    """

    n: int
    mean: float
    std: float
    ci95: tuple[float, float]

    def as_dict(self) -> dict[str, float | int | list[float]]:
        """JSON-ready form."""
        return {"n": self.n, "mean": self.mean, "std": self.std, "ci95": list(self.ci95)}


def summarize(values: ArrayLike, confidence: float = CONFIDENCE) -> Summary:
    """Summarise a sample, ignoring NaN.

    Parameters
    ----------
    values : array_like, shape (n,)
        The sample.
    confidence : float, optional
        Level of the interval.

    Returns
    -------
    Summary
        n, mean, std and the t-interval of the mean (NaN when the sample is empty).
    """
    x = np.asarray(values, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return Summary(0, float("nan"), float("nan"), (float("nan"), float("nan")))
    mean = float(x.mean())
    if n == 1:
        return Summary(1, mean, 0.0, (mean, mean))
    std = float(x.std(ddof=1))
    from scipy import stats as sps  # ~1 s to import (scipy.optimize, ndimage): when used

    half = float(sps.t.ppf(0.5 + confidence / 2.0, n - 1)) * std / np.sqrt(n)
    return Summary(n, mean, std, (mean - half, mean + half))


@dataclass(frozen=True)
class PairedComparison:
    """A paired comparison of two strategies over the same seeds.

    Attributes
    ----------
    n : int
        Number of pairs.
    mean_difference : float
        Mean of ``a - b``.
    ci95 : tuple of float
        t-interval of the mean difference.
    t_pvalue : float
        Two-sided paired t-test p-value.
    wilcoxon_pvalue : float
        Two-sided Wilcoxon signed-rank p-value (NaN when all differences are zero).
    a_better : int
        Pairs where ``a < b`` (lower error is better).
    """

    n: int
    mean_difference: float
    ci95: tuple[float, float]
    t_pvalue: float
    wilcoxon_pvalue: float
    a_better: int


def paired_comparison(a: ArrayLike, b: ArrayLike) -> PairedComparison:
    """Compare paired samples ``a`` and ``b`` (same seeds, same order).

    Parameters
    ----------
    a, b : array_like, shape (n,)
        Values of the two strategies, e.g. final mapping errors.

    Returns
    -------
    PairedComparison
        Mean difference with its interval, paired t and Wilcoxon p-values, wins of ``a``.
    """
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    d = x - y
    s = summarize(d)
    from scipy import stats as sps

    t_p = float(sps.ttest_rel(x, y).pvalue) if d.size > 1 and np.any(d != d[0]) else float("nan")
    w_p = float(sps.wilcoxon(x, y).pvalue) if d.size > 1 and np.any(d != 0) else float("nan")
    return PairedComparison(s.n, s.mean, s.ci95, t_p, w_p, int(np.sum(d < 0)))


@dataclass(frozen=True)
class MedianSummary:
    """Median of a sample that may hold "never" (+inf), with a distribution-free interval.

    Attributes
    ----------
    n : int
        Sample size (NaN dropped; +inf kept as "not reached").
    reached : int
        Values that are finite.
    median : float
        Sample median (+inf when at least half the values are +inf).
    ci95 : tuple of float
        Order-statistic interval of the median at ``CONFIDENCE`` (binomial, no
        distributional assumption; +inf ends where too few runs reached).
    """

    n: int
    reached: int
    median: float
    ci95: tuple[float, float]

    def as_dict(self) -> dict[str, float | int | list[float] | None]:
        """JSON-ready form (None for +inf: "not reached")."""
        def fin(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None
        return {"n": self.n, "reached": self.reached, "median": fin(self.median),
                "ci95": [fin(self.ci95[0]), fin(self.ci95[1])]}  # type: ignore[list-item]


def median_with_interval(values: ArrayLike, confidence: float = CONFIDENCE) -> MedianSummary:
    """Median and its order-statistic confidence interval.

    Parameters
    ----------
    values : array_like, shape (n,)
        The sample; +inf stands for a run that never reached the event, NaN is dropped.
    confidence : float, optional
        Level of the interval.

    Returns
    -------
    MedianSummary
        The interval [x_(l), x_(u)] of the sorted sample with l, u the binomial(n, 1/2)
        quantiles, so that P(x_(l) <= median <= x_(u)) >= ``confidence``.
    """
    x = np.sort(np.asarray(values, dtype=np.float64).ravel())
    x = x[~np.isnan(x)]
    n = int(x.size)
    if n == 0:
        nan = float("nan")
        return MedianSummary(0, 0, nan, (nan, nan))
    # The j-th order statistic (1-based) lies below the median with P(B >= j), B ~ Bin(n, 1/2):
    # the largest j with P(B <= j - 1) <= alpha/2 is binom.ppf(alpha/2) (clamped), and the
    # upper bound mirrors it.
    alpha = 1.0 - confidence
    from scipy import stats as sps

    j = int(sps.binom.ppf(alpha / 2.0, n, 0.5))
    if sps.binom.cdf(j - 1, n, 0.5) > alpha / 2.0:
        j -= 1
    lo = min(max(j - 1, 0), n - 1)  # 0-based
    hi = n - 1 - lo
    return MedianSummary(n, int(np.isfinite(x).sum()), float(np.median(x)),
                         (float(x[lo]), float(x[hi])))
