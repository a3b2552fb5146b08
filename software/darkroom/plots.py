"""Matplotlib (Agg) figures like thesis Fig. 4.3: per-axis position traces of our
estimators against a reference, and the position / orientation error over time."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_comparison(path, reference, series, title=""):
    """reference: (M, 4) [t, x, y, z]; series: {label: comparison dict from
    agreement.compare_poses}. Writes a 4-row figure (x, y, z, error) to ``path``."""
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    t0 = reference[0, 0] if len(reference) else 0.0
    for i, name in enumerate("xyz"):
        ax[i].plot(reference[:, 0] - t0, reference[:, 1 + i], color="m", lw=2, label="reference")
        for label, c in series.items():
            if c.get("n"):
                ax[i].plot(c["t"] - t0, c["ours_t"][:, i], lw=1, label=label)
        ax[i].set_ylabel(f"{name} [m]")
    for label, c in series.items():
        if c.get("n"):
            ax[3].plot(c["t"] - t0, c["pos_err_m"] * 1e3, lw=1, label=f"{label} pos")
    ax[3].set_ylabel("position error [mm]")
    ax[3].set_xlabel("time [s]")
    ax[0].legend(fontsize=7, loc="best")
    ax[3].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_residuals(path, series, title=""):
    """Angle-residual figure of a fit: series = {label: (t (K,) s or None, residual (K,) rad)};
    top: residual over time (urad), bottom: histogram. Writes ``path``."""
    import numpy as np
    fig, ax = plt.subplots(2, 1, figsize=(9, 7))
    for label, (t, r) in series.items():
        r = np.asarray(r) * 1e6
        ax[0].plot(np.arange(len(r)) if t is None else t, r, ".", ms=2, label=label)
        ax[1].hist(r[np.isfinite(r)], bins=80, histtype="step", label=f"{label} rms {np.sqrt(np.nanmean(r ** 2)):.0f} urad")
    ax[0].set_ylabel("residual [urad]")
    ax[0].set_xlabel("time [s]")
    ax[1].set_xlabel("residual [urad]")
    ax[1].set_yscale("log")
    ax[0].legend(fontsize=7), ax[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
