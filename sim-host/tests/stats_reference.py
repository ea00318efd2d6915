#!/usr/bin/env python3
"""Check sim-host's campaign statistics against numpy and scipy.

Input: a JSON file written by tests/stats.rs with the sample and the Rust
results. Exit status 1 on the first disagreement."""
import json
import sys

import numpy as np
from scipy import stats

d = json.load(open(sys.argv[1]))
x = np.array(d["x"])
fail = []


def check(name, got, want, tol):
    err = abs(got - want)
    status = "ok" if err <= tol else "FAIL"
    print(f"{status:4} {name:<28} rust {got:.12g} reference {want:.12g} |diff| {err:.2e} (tol {tol:.1e})")
    if err > tol:
        fail.append(name)


check("mean", d["mean"], x.mean(), 1e-12 * abs(x.mean()))
check("std (ddof=1)", d["std"], x.std(ddof=1), 1e-12 * x.std())
for p, v in d["percentiles"]:
    check(f"percentile {p}", v, np.percentile(x, 100 * p), 1e-12 * abs(v))
# Silverman's rule, and the KDE as scipy's gaussian_kde with the same kernel width.
h = (4 * x.std(ddof=1) ** 5 / (3 * len(x))) ** 0.2
check("silverman h", d["h"], h, 1e-12 * h)
kde = stats.gaussian_kde(x, bw_method=d["h"] / x.std(ddof=1))
for q, p, c in zip(d["grid"], d["pdf"], d["cdf"]):
    check(f"kde pdf at {q:g}", p, kde.evaluate([q])[0], 1e-12 + 1e-9 * p)
    check(f"kde cdf at {q:g}", c, kde.integrate_box_1d(-np.inf, q), 1e-9)
# KQE: the weighted order statistics of docs/METHODS.md §5, written independently.
s = np.sort(x)
n = len(s)
for p, v in d["kqe"]:
    hp = np.sqrt(p * (1 - p) / n)
    w = stats.norm.pdf((np.arange(1, n + 1) / n - p) / hp)
    check(f"kqe {p}", v, (w * s).sum() / w.sum(), 1e-10 * v)
    # and it lies within the order-statistic 95 % interval of the quantile
    k = stats.binom.ppf([0.025, 0.975], n, p).astype(int)
    if not (s[k[0] - 1] <= v <= s[k[1]]):
        fail.append(f"kqe {p} outside the order-statistic interval")
# Gamma MLE with location 0.
k, _, theta = stats.gamma.fit(x, floc=0)
check("gamma shape", d["gamma"][0], k, 1e-7 * k)
check("gamma scale", d["gamma"][1], theta, 1e-7 * theta)
# The bootstrap interval of p95 against the distribution-free one from
# order statistics (binomial ranks): both estimate the same interval.
lo, hi = stats.binom.ppf([0.025, 0.975], n, 0.95).astype(int)
ref = (s[lo - 1], s[hi - 1])
width = ref[1] - ref[0]
check("p95 CI low", d["p95_ci"][0], ref[0], 0.35 * width)
check("p95 CI high", d["p95_ci"][1], ref[1], 0.35 * width)
if fail:
    print("disagreements:", ", ".join(fail))
    sys.exit(1)
