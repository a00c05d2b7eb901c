"""Plots of fitted learners (matplotlib, Agg backend, imported lazily)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["convergence_plot"]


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
