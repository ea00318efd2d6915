#!/usr/bin/env python3
"""Redraw a campaign's figures from its parquet parts with pandas and
matplotlib: PDF and CDF of the stochastic delta-v per law (with a gamma
fit), a histogram of every flyby error, the dispersion at each flyby (the
Earth-Moon kind: the CDFs of each TCM and of the HIM, the arrival's miss on
the synodic axes); with the filter in the loop, the knowledge history (RMS error and 3 sigma per RTN
axis, mean NEES) recomputed from the `hist_*` columns, also written as
knowledge.csv.

    python3 scripts/campaign_figures.py campaign-europa [--out DIR]

Columns are documented in sim-host/src/campaign/store.rs; one row per sample and
law, `error` empty when the sample flew.
"""
import argparse
import glob
import json
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

COLORS = {"tg": "tab:blue", "dg": "tab:red"}
QUANTITIES = ["epoch_s", "altitude_km", "latitude_deg"]


def load(directory):
    parts = sorted(glob.glob(os.path.join(directory, "samples", "part-*.parquet")))
    if not parts:
        raise SystemExit(f"{directory}: no samples/part-*.parquet")
    df = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    return df[df["error"] == ""].sort_values(["sample", "law"])


def gamma_pdf(x, k, theta):
    return np.exp((k - 1) * np.log(x) - x / theta - math.lgamma(k) - k * math.log(theta))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="campaign directory (its --out)")
    ap.add_argument("--out", help="figure directory (default DIR/figures)")
    a = ap.parse_args()
    out = a.out or os.path.join(a.dir, "figures")
    os.makedirs(out, exist_ok=True)
    df = load(a.dir)
    with open(os.path.join(a.dir, "summary.json")) as f:
        summary = json.load(f)
    flybys = [f["label"] for f in summary["campaign"]["flybys"]]
    laws = [law for law in ("tg", "dg") if law in set(df["law"])]

    fig, (pdf, cdf) = plt.subplots(1, 2, figsize=(11, 4))
    hi = df["total_dv_mps"].max() * 1.05
    grid = np.linspace(hi * 1e-3, hi, 400)
    for law in laws:
        x = np.sort(df.loc[df["law"] == law, "total_dv_mps"].to_numpy())
        c = COLORS[law]
        pdf.hist(x, bins=40, range=(0, hi), density=True, alpha=0.35, color=c, label=f"{law.upper()} histogram")
        cdf.step(x, np.arange(1, len(x) + 1) / len(x), where="post", color=c, label=f"{law.upper()} empirical")
        g = summary[law]["dv_total_mps"].get("gamma")
        if g:
            lab = f"{law.upper()} gamma k={g['shape']:.2f} θ={g['scale']:.2f}"
            pdf.plot(grid, gamma_pdf(grid, g["shape"], g["scale"]), "--", color=c, label=lab)
            cum = np.cumsum(gamma_pdf(grid, g["shape"], g["scale"])) * (grid[1] - grid[0])
            cdf.plot(grid, cum, "--", color=c, label=lab)
    pdf.set(xlabel="Σ‖Δv‖, m/s", ylabel="density", title="PDF of the stochastic Δv")
    cdf.set(xlabel="Σ‖Δv‖, m/s", ylabel="probability", title="CDF of the stochastic Δv")
    pdf.legend(fontsize=7)
    cdf.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "dv.png"), dpi=120)

    written = ["dv.png"]
    if flybys:
        fig, axes = plt.subplots(len(flybys), len(QUANTITIES), figsize=(12, 2.6 * len(flybys)), squeeze=False)
        for i, label in enumerate(flybys):
            for j, q in enumerate(QUANTITIES):
                col = f"{label}_{q}"
                lo, hi = np.nanpercentile(df[col], [0.5, 99.5])
                for law in laws:
                    axes[i][j].hist(df.loc[df["law"] == law, col], bins=40, range=(lo, hi), histtype="step", color=COLORS[law], label=law.upper())
                axes[i][j].set_title(f"{label} {q.replace('_', ' ')} error", fontsize=9)
                axes[i][j].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "flyby_errors.png"), dpi=110)

        fig, axes = plt.subplots(1, len(flybys), figsize=(3.2 * len(flybys), 3.2), squeeze=False)
        for i, label in enumerate(flybys):
            for law in laws:
                d = df[df["law"] == law]
                axes[0][i].scatter(d[f"{label}_epoch_s"], d[f"{label}_altitude_km"], s=4, alpha=0.5, color=COLORS[law], label=law.upper())
            axes[0][i].set(title=f"{label} dispersion", xlabel="C/A epoch error, s", ylabel="altitude error, km")
            axes[0][i].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "dispersion.png"), dpi=110)
        written += ["flyby_errors.png", "dispersion.png"]
    if "him_mps" in df.columns:
        arrival(df, laws, out)
        written.append("arrival.png")
    if "hist_nees" in df.columns:
        knowledge(df, summary, laws, out)
        written += ["knowledge.png", "knowledge.csv"]
    print(f"{len(df)} rows ({', '.join(laws)}) -> {out}/{', '.join(written)}")


def arrival(df, laws, out):
    """The Earth-Moon kind: the CDFs of each TCM's and the HIM's magnitude,
    and the arrival's miss from the quasi-halo on the synodic axes."""
    fig, (cdf, xy, xz) = plt.subplots(1, 3, figsize=(15, 4))
    tcms = sorted(c for c in df.columns if c.startswith("tcm") and c.endswith("_mps") and c[3:-4].isdigit())
    for law in laws:
        d = df[df["law"] == law]
        for col, style in [(c, "-") for c in tcms] + [("him_mps", "--")]:
            x = np.sort(d[col].to_numpy())
            cdf.step(x, np.arange(1, len(x) + 1) / len(x), style, where="post", label=f"{law.upper()} {col.replace('_mps', '')}")
        xy.scatter(d["arrival_x_km"], d["arrival_y_km"], s=4, alpha=0.5, color=COLORS[law], label=law.upper())
        xz.scatter(d["arrival_x_km"], d["arrival_z_km"], s=4, alpha=0.5, color=COLORS[law], label=law.upper())
    cdf.set(xlabel="‖Δv‖, m/s", ylabel="probability", title="CDF of each TCM and of the HIM")
    xy.set(xlabel="x (Earth to Moon), km", ylabel="y, km", title="arrival miss, synodic x-y")
    xz.set(xlabel="x (Earth to Moon), km", ylabel="z (orbit normal), km", title="arrival miss, synodic x-z")
    for ax in (cdf, xy, xz):
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "arrival.png"), dpi=110)


def knowledge(df, summary, laws, out):
    """RMS over the samples, per history epoch, of each hist_ quantity
    (NaN where no estimate), the mean NEES; a figure and a CSV."""
    days = np.array([h["day"] for h in summary["campaign"]["history"]])
    arcs = np.array([h["arc"] for h in summary["campaign"]["history"]])
    rows = []
    fig, axes = plt.subplots(len(laws), 3, figsize=(14, 3.6 * len(laws)), squeeze=False)
    for i, law in enumerate(laws):
        d = df[df["law"] == law]
        get = lambda q: np.stack(d[f"hist_{q}"].to_numpy()).astype(float)  # noqa: E731
        nees = get("nees")
        ok = np.isfinite(nees)
        rms = lambda q: np.sqrt(np.nansum(np.where(ok, get(q), np.nan) ** 2, axis=0) / ok.sum(axis=0))  # noqa: E731
        table = {"day": days, "arc": arcs, "law": law, "samples": ok.sum(axis=0)}
        table["nees_mean"] = np.nansum(np.where(ok, nees, np.nan), axis=0) / ok.sum(axis=0)
        for a in "rtn":
            for u in ("km", "mps"):
                table[f"err_rms_{a}_{u}"] = rms(f"err_{a}_{u}")
                table[f"sigma_{a}_{u}"] = rms(f"sig_{a}_{u}")
        rows.append(pd.DataFrame(table))
        for j, (a, c) in enumerate(zip("rtn", ("tab:blue", "tab:green", "tab:purple"))):
            ax = axes[i][j]
            for arc in np.unique(arcs):
                m = arcs == arc
                ax.semilogy(days[m], table[f"err_rms_{a}_km"][m], color=c, label="RMS error" if arc == 0 else None)
                ax.semilogy(days[m], 3 * table[f"sigma_{a}_km"][m], "--", color=c, label="3σ" if arc == 0 else None)
            ax.set(title=f"{law.upper()} {a.upper()} position knowledge", xlabel="days from the phase start", ylabel="km")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "knowledge.png"), dpi=110)
    pd.concat(rows).to_csv(os.path.join(out, "knowledge.csv"), index=False)


if __name__ == "__main__":
    main()
