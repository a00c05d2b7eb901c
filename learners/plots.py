"""Plots of fitted learners (matplotlib, Agg backend, imported lazily)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["adhdp_history_plot", "convergence_plot"]


def convergence_plot(histories: Mapping[str, NDArray[np.float64]], path: Path) -> None:
    """‖S⁽ⁱ⁺¹⁾ − S⁽ⁱ⁾‖_F per iteration, one panel per policy, log y (the paper's Fig. 2), as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    names = list(histories)
    cols = 2 if len(names) > 1 else 1
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.0 * cols, 3.2 * rows), squeeze=False)
    for k, name in enumerate(names):
        ax = axes[k // cols][k % cols]
        h = np.asarray(histories[name], dtype=np.float64)
        it = np.arange(2, h.size + 2)
        positive = h > 0
        if positive.any():
            ax.semilogy(it[positive], h[positive], marker="o", markersize=3)
        ax.set_title(f"({chr(ord('a') + k)}) {name}" if len(names) > 1 else name)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("iteration i")
        ax.set_ylabel(r"$\|S^{(i)} - S^{(i-1)}\|_F$")
        ax.grid(True, which="both", alpha=0.3)
    for k in range(len(names), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def adhdp_history_plot(history: Mapping[str, list[float]], path: Path) -> None:
    """An ADHDP fit stride by stride: Ū_c and the critic's Ṽ (cost units), d (deg), TD error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = np.arange(len(history["uc"]))
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.0), sharex=True)
    axes[0].plot(k, history["uc"], color="k", label="Ū_c (eq. 10–11)")
    axes[0].plot(k, history["value"], alpha=0.7, label="critic Ṽ(x', π(x'))")
    axes[0].set_ylabel("cost units")
    axes[0].legend(fontsize=8)
    axes[1].plot(k, np.degrees(np.asarray(history["d"], dtype=np.float64)))
    axes[1].set_ylabel("actor d (deg)")
    axes[2].plot(k, history["td_error"], linewidth=0.8)
    axes[2].set_ylabel("TD error δ (eq. 9)")
    axes[2].set_xlabel("stride")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
