"""Statistics of a Monte Carlo campaign: exact binomial intervals, paired comparisons, quantiles.

All intervals are two-sided at confidence ``conf`` (0.95 by default).
"""

from __future__ import annotations

import math

import numpy as np


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and ``noun`` in the number's grammar: "1 case", "0 cases", "2 samples"."""
    return f"{n} {noun if n == 1 else (plural or noun + 's')}"


def clopper_pearson(k: int, n: int, conf: float = 0.95) -> tuple:
    """Exact (Clopper & Pearson 1934) interval for a binomial probability from ``k`` successes in
    ``n`` trials: the beta quantiles ``B(a/2; k, n-k+1)`` and ``B(1-a/2; k+1, n-k)``, with 0 (1)
    at k = 0 (k = n). Coverage is at least ``conf`` for every true probability. ``n`` = 0 gives
    (0, 1)."""
    from scipy.stats import beta

    if n == 0:
        return (0.0, 1.0)
    a = 1.0 - conf
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2.0, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - a / 2.0, k + 1, n - k))
    return (lo, hi)


def proportion(flags, conf: float = 0.95) -> dict:
    """{value, ci95, count, n} of a boolean array (value None when n = 0)."""
    flags = np.asarray(flags, dtype=bool)
    n, k = int(flags.size), int(flags.sum())
    lo, hi = clopper_pearson(k, n, conf)
    return dict(value=(k / n if n else None), ci95=[lo, hi], count=k, n=n)


def paired_binary(a, b, conf: float = 0.95) -> dict:
    """Effect of going from arm ``a`` to arm ``b`` on a binary outcome observed on the same
    samples: the difference of the rates ``p_b - p_a`` = (c - d) / n with d = #(a and not b),
    c = #(b and not a) (the discordant pairs).

    ``ci95``: exact and conservative, from Clopper-Pearson intervals at confidence
    1 - (1 - conf)/2 on the two discordant-pair rates (Bonferroni: both hold together with
    probability >= conf, and p_b - p_a = pi_c - pi_d lies in [lo_c - hi_d, hi_c - lo_d]).
    ``mcnemar_exact_p``: the exact McNemar test (c ~ Binomial(c + d, 1/2) under no effect).
    """
    from scipy.stats import binomtest

    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    n = int(a.size)
    d, c = int(np.sum(a & ~b)), int(np.sum(b & ~a))
    conf2 = 1.0 - (1.0 - conf) / 2.0
    lo_c, hi_c = clopper_pearson(c, n, conf2)
    lo_d, hi_d = clopper_pearson(d, n, conf2)
    p = float(binomtest(c, c + d, 0.5).pvalue) if c + d else 1.0
    return dict(
        pairs=n,
        rate_from=(float(a.mean()) if n else None),
        rate_to=(float(b.mean()) if n else None),
        difference=((c - d) / n if n else None),
        ci95=[max(-1.0, lo_c - hi_d), min(1.0, hi_c - lo_d)],
        discordant=dict(only_from=d, only_to=c),
        mcnemar_exact_p=p,
    )


def paired_continuous(x_a, x_b, seed: int, conf: float = 0.95, n_boot: int = 2000) -> dict:
    """Effect of going from arm ``a`` to ``b`` on a continuous outcome of the same samples:
    the mean and median of the paired differences ``b - a``, the paired-t interval of the mean
    (Student) and a percentile bootstrap interval of the mean (``n_boot`` resamples of the pairs,
    drawn from ``seed``)."""
    from scipy.stats import t as student

    x_a, x_b = np.asarray(x_a, dtype=float), np.asarray(x_b, dtype=float)
    dlt = x_b - x_a
    n = int(dlt.size)
    if n == 0:
        return dict(
            pairs=0,
            mean_difference=None,
            median_difference=None,
            ci95_t=None,
            ci95_bootstrap=None,
            mean_from=None,
            mean_to=None,
        )
    mean = float(dlt.mean())
    if n > 1:
        se = float(dlt.std(ddof=1)) / math.sqrt(n)
        h = float(student.ppf(0.5 + conf / 2.0, n - 1)) * se
        ci_t = [mean - h, mean + h]
        rng = np.random.default_rng(seed)
        boot = np.empty(n_boot)
        for j in range(n_boot):  # pairs resampled together: the pairing is kept
            boot[j] = dlt[rng.integers(0, n, n)].mean()
        q = np.quantile(boot, [(1.0 - conf) / 2.0, 0.5 + conf / 2.0])
        ci_b = [float(q[0]), float(q[1])]
    else:
        ci_t = ci_b = None
    return dict(
        pairs=n,
        mean_from=float(x_a.mean()),
        mean_to=float(x_b.mean()),
        mean_difference=mean,
        median_difference=float(np.median(dlt)),
        ci95_t=ci_t,
        ci95_bootstrap=ci_b,
    )


QUANTILES = (0.5, 0.9, 0.95, 0.99)


def quantiles(x) -> dict:
    """p50, p90, p95, p99 (linear interpolation) and max of ``x``; None when empty."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {**{f"p{round(q * 100)}": None for q in QUANTILES}, "max": None}
    qs = np.quantile(x, QUANTILES)
    return {
        **{f"p{round(q * 100)}": float(v) for q, v in zip(QUANTILES, qs, strict=True)},
        "max": float(x.max()),
    }


def exceedance_curve(x, grid, conf: float = 0.95) -> tuple:
    """P(X > g) for g in ``grid`` with pointwise Clopper-Pearson bands: (p, lo, hi) arrays."""
    x = np.sort(np.asarray(x, dtype=float))
    n = x.size
    k = n - np.searchsorted(x, grid, side="right")
    ci = np.array([clopper_pearson(int(kk), n, conf) for kk in k]).reshape(-1, 2)
    return k / max(n, 1), ci[:, 0], ci[:, 1]


def spearman(x, y) -> float | None:
    """Spearman rank correlation (ties averaged); None when either is constant."""
    from scipy.stats import rankdata

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    rx, ry = rankdata(x), rankdata(y)
    return float(np.corrcoef(rx, ry)[0, 1])
