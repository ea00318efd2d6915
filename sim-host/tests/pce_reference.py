#!/usr/bin/env python3
"""Check sim-host's PCE-CUT6 statistics against chaospy.

Input: a JSON file written by tests/pce.rs (mean, std and sampled 95th
percentile of sim-host's order-3 expansion of the map below). chaospy fits
the same order-3 expansion by a Gaussian tensor quadrature of 7^6 points
(exact for every product the projection needs); the map's own moments come
from a 10^6 Monte Carlo. Exit status 1 on the first disagreement."""
import json
import sys

import chaospy
import numpy as np

d = json.load(open(sys.argv[1]))
fail = []


def f(x):
    return np.exp(0.15 * x[0] + 0.1 * x[1]) + 0.5 * np.sin(0.4 * x[2]) * x[3] + 0.2 * x[4] ** 2 * x[5] + 0.3 * x[0] * x[4]


def check(name, got, want, tol):
    err = abs(got - want)
    status = "ok" if err <= tol else "FAIL"
    print(f"{status:4} {name:<34} rust {got:.10g} reference {want:.10g} |diff| {err:.2e} (tol {tol:.1e})")
    if err > tol:
        fail.append(name)


dist = chaospy.Iid(chaospy.Normal(0, 1), 6)
expansion = chaospy.generate_expansion(3, dist, normed=True)
nodes, weights = chaospy.generate_quadrature(6, dist, rule="gaussian")
model = chaospy.fit_quadrature(expansion, nodes, weights, f(nodes))
mean, std = float(chaospy.E(model, dist)), float(chaospy.Std(model, dist))
rng = np.random.default_rng(11)
xs = rng.standard_normal((6, 1_000_000))
p95 = float(np.percentile(model(*xs), 95))
truth = f(xs)

# The two projections differ only by CUT6's aliasing: it integrates degree 7,
# so the map's terms of degree >= 5 beyond an order-3 basis function leak in,
# the largest being 0.5 (0.4 x2)^5/5! x3, a coefficient of 4e-5: 1e-4.
check("mean against chaospy's PCE", d["mean"], mean, 1e-4)
check("std against chaospy's PCE", d["std"], std, 1e-4)
# Sampled 95th percentiles, 1e5 draws against 1e6: the standard error of a
# sample 95th percentile is sqrt(p(1-p)/n)/pdf ~ 0.002 here; 5 of them.
check("p95 against chaospy's PCE sampled", d["p95"], p95, 1e-2)
# Against the map itself (1e6 samples): its neglected order-4+ content and
# the sampling error, a few 1e-3.
check("mean against the map", d["mean"], truth.mean(), 5e-3)
check("std against the map", d["std"], truth.std(), 5e-3)
print(f"{d['points']} CUT6 points against {len(weights)} Gaussian tensor points")
sys.exit(1 if fail else 0)
