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
