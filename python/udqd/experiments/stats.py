"""Summaries as the authors computed them: medians and 25/75 % percentiles
over runs, and two-sample Kolmogorov–Smirnov tests between variants."""

from __future__ import annotations

import numpy as np

#: Significance levels of the asterisks: ``*`` p < 0.05, ``**`` p < 0.005
#: (the two levels of the authors' ``mutationRateComparisons.m``).
SIGNIFICANCE = (0.05, 0.005)
METRICS = ("correct", "incorrect", "drift")


def quantiles(values) -> tuple[float, float, float]:
    """(median, 25 %, 75 % percentile) of the finite values; NaN if none.
    Percentiles by MATLAB's ``prctile`` rule (numpy's ``"hazen"``), which
    the authors' figures used."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if not len(v):
        return (np.nan, np.nan, np.nan)
    p25, p50, p75 = np.percentile(v, [25, 50, 75], method="hazen")
    return float(p50), float(p25), float(p75)


def stars(p: float) -> str:
    """``**`` below 0.005, ``*`` below 0.05, else ``""``."""
    if not np.isfinite(p):
        return ""
    return "*" * sum(p < level for level in SIGNIFICANCE)


def ks_table(df, by=("task", "mutation_rate"), a="combined", b="seeding", metrics=METRICS):
    """Two-sample KS test (``scipy.stats.ks_2samp``) between variant ``a``'s
    and ``b``'s runs in each group of ``by``, per metric: a DataFrame with
    ``<metric> D``, ``<metric> p`` and ``<metric> sig`` (asterisks)."""
    import pandas as pd
    from scipy.stats import ks_2samp

    rows = []
    for key, g in df.groupby(list(by), sort=True):
        row = dict(zip(by, key if isinstance(key, tuple) else (key,)))
        for m in metrics:
            x = g.loc[g["variant"] == a, m].dropna().to_numpy()
            y = g.loc[g["variant"] == b, m].dropna().to_numpy()
            if len(x) and len(y):
                res = ks_2samp(x, y)
                d, p = float(res.statistic), float(res.pvalue)
            else:
                d, p = np.nan, np.nan
            row.update({f"{m} D": d, f"{m} p": p, f"{m} sig": stars(p)})
        rows.append(row)
    return pd.DataFrame(rows)
