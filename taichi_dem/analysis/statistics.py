"""Means and their standard errors for correlated time series: block averages and the
integrated autocorrelation time."""
from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np


# --------------------------------------------------------------------------------------------
# time series


class BlockAverage(NamedTuple):
    """Mean of a series and its standard error from block means."""
    mean: float
    se: float           #: standard error of ``mean``; NaN with fewer than 2 blocks
    n_blocks: int
    block_length: int   #: values (snapshots) per block


def autocorrelation_time(series, c: float = 5.0) -> float:
    """Integrated autocorrelation time ``tau = 1/2 + sum_k rho_k`` of a series, in samples.

    ``rho_k`` is the sample autocorrelation at lag ``k`` (FFT, biased
    estimator); the sum runs to Sokal's self-consistent window, the smallest
    ``M`` with ``M >= c tau(M)``. An uncorrelated series has ``tau = 1/2``;
    AR(1) with coefficient ``phi`` has ``(1 + phi) / (2 (1 - phi))``; the
    variance of the mean of ``n`` values is ``2 tau var / n``.
    """
    x = np.asarray(series, float).ravel()
    x = x[np.isfinite(x)]
    n = len(x)
    if n < 2:
        return 0.5
    x = x - x.mean()
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    if acf[0] <= 0:
        return 0.5
    acf = acf / acf[0]
    tau = 0.5 + np.cumsum(acf[1:])                      # tau(M), M = 1 .. n-1
    window = np.nonzero(np.arange(1, n) >= c * tau)[0]
    return float(tau[window[0]] if len(window) else tau[-1])


def block_average(series, n_blocks: int | None = None) -> BlockAverage:
    """Mean of a time series and its standard error from the means of consecutive blocks.

    The series (e.g. one angle per snapshot, NaNs dropped) is cut into
    ``n_blocks`` blocks of equal length ``b = n // n_blocks``; the earliest
    ``n - n_blocks b`` values are dropped (the start of a run is the least
    settled). ``se`` is the standard deviation of the block means (ddof 1)
    over ``sqrt(n_blocks)``, valid when the blocks are longer than the
    series' correlation time.

    Block length: ``n_blocks`` fixed (5 to 10 is usual, when the series is
    known to span many correlation times), or ``None`` (automatic): ``b =
    ceil(10 tau)`` with ``tau`` from :func:`autocorrelation_time`, i.e. five
    times the statistical inefficiency ``2 tau``. Adjacent block means then
    correlate by about ``tau / b``, so the SE is low by at most ~5 %; the
    block count is then whatever the series allows, with a warning when it
    is below 5 (the SE itself is then uncertain by more than a third).
    """
    x = np.asarray(series, float).ravel()
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return BlockAverage(float("nan"), float("nan"), 0, 0)
    if n_blocks is None:
        b = max(1, int(math.ceil(10.0 * autocorrelation_time(x))))
        m = n // b
        if m < 5:
            warnings.warn(f"block_average: {n} values give only {m} blocks of {b} (10 correlation "
                          f"times); the standard error is rough", stacklevel=2)
    else:
        m = int(n_blocks)
        if m < 1:
            raise ValueError(f"n_blocks must be >= 1, got {n_blocks!r}")
        m = min(m, n)
        b = n // m
    if m < 2:
        return BlockAverage(float(x.mean()), float("nan"), m, b if m else n)
    means = x[n - m * b:].reshape(m, b).mean(axis=1)
    return BlockAverage(float(means.mean()), float(means.std(ddof=1) / math.sqrt(m)), m, b)
