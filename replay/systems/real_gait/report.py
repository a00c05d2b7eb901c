"""The real-gait report: figures of predicted vs measured over the gait cycle and the markdown
summary of report.json (every number read from the report document, none typed in)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.util import atomic_write
from replay.systems.real_gait.evaluate import ACTION_NAME, ANGLE_NAMES, Held
from replay.systems.real_gait.sources import JOINTS, WinterBands

__all__ = ["write_figures", "write_markdown"]

_GRID = np.linspace(0.0, 1.0, 101)[:-1]


def _on_grid(phases: list[Any], values: list[Any]) -> Any:
    return np.array([np.interp(_GRID, p, v) for p, v in zip(phases, values, strict=True)])


def _band(ax: Any, curves: Any, color: str, label: str, scale: float = 1.0) -> None:
    m, s = curves.mean(axis=0) * scale, curves.std(axis=0) * scale
    ax.plot(100 * _GRID, m, color=color, label=label)
    ax.fill_between(100 * _GRID, m - s, m + s, color=color, alpha=0.2)


def _fig_bc(path: Path, runs: dict[str, Held], w: WinterBands) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 3.6), sharey=True)
    for ax, (title, h) in zip(np.atleast_1d(axes), runs.items(), strict=True):
        ph = [c.phase for c in h.cycles]
        _band(ax, _on_grid(ph, [c.ankle_moment_nm_per_kg for c in h.cycles]), "k",
              "measured (mean ± SD)")
        _band(ax, _on_grid(ph, h.bc), "tab:red", "BC")
        _band(ax, _on_grid(ph, h.ref), "tab:blue", "phase mean")
        ax.plot(100 * w.phase, w.moment_mean[:, 2], "g--", lw=1, label="Winter mean")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("gait cycle (%)")
    np.atleast_1d(axes)[0].set_ylabel("ankle moment (N·m/kg, plantarflexor +)")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


def _fig_gmr(path: Path, runs: dict[str, Held], w: WinterBands) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    deg = 180.0 / math.pi
    fig, axes = plt.subplots(3, len(runs), figsize=(4.2 * len(runs), 8), squeeze=False)
    for col, (title, h) in enumerate(runs.items()):
        ph = [c.phase for c in h.cycles]
        for j, joint in enumerate(JOINTS):
            ax = axes[j, col]
            meas = _on_grid(ph, [c.angles_rad[:, j] for c in h.cycles]) * deg
            for row in meas:
                ax.plot(100 * _GRID, row, color="0.6", lw=0.5)
            mu = _on_grid(ph, [m[:, j] for m in h.gmr_mean]).mean(axis=0) * deg
            sd = _on_grid(ph, [s[:, j] for s in h.gmr_sd]).mean(axis=0) * deg
            ax.plot(100 * _GRID, mu, color="tab:red", label="GMR mean ± 2σ")
            ax.fill_between(100 * _GRID, mu - 2 * sd, mu + 2 * sd, color="tab:red", alpha=0.2)
            wm, ws = w.angle_mean_rad[:, j] * deg, w.angle_sd_rad[:, j] * deg
            ax.plot(100 * w.phase, wm, "g--", lw=1, label="Winter mean ± SD")
            ax.fill_between(100 * w.phase, wm - ws, wm + ws, color="g", alpha=0.1)
            ax.set_ylabel(f"{joint} (°)")
            if j == 0:
                ax.set_title(title, fontsize=9)
            if j == 2:
                ax.set_xlabel("gait cycle (%)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


def write_figures(out: Path, loco: dict[str, Held], cross: dict[str, Held], w: WinterBands
                  ) -> dict[str, Path]:
    """fig_bc.png (ankle moment: measured, BC, phase mean; every held-out set) and fig_gmr.png
    (angles: held-out cycles, GMR mean ± 2σ, Winter's band)."""
    runs = {f"leave-one-cycle-out, {k}": h for k, h in loco.items()}
    runs.update({f"cross-lab, {k}": h for k, h in cross.items()})
    paths = {"fig_bc": out / "fig_bc.png", "fig_gmr": out / "fig_gmr.png"}
    atomic_write(paths["fig_bc"], lambda p: _fig_bc(p, runs, w), suffix=".png")
    atomic_write(paths["fig_gmr"], lambda p: _fig_gmr(p, runs, w), suffix=".png")
    return paths


def _ci(e: dict[str, Any], scale: float = 1.0, digits: int = 3) -> str:
    lo, hi = e["ci95"]
    return f"{e['value'] * scale:.{digits}g} [{lo * scale:.{digits}g}, {hi * scale:.{digits}g}]"


def _scale(name: str) -> tuple[float, str]:
    return (180.0 / math.pi, "°") if name.endswith("_rad") else (1.0, " N·m/kg")


def write_markdown(doc: dict[str, Any], short: bool = False) -> list[str]:
    """report.md (``short``: the console summary) from the report document."""
    lines = ["# gait demo real-gait: open loop on held-out cycles of real recordings", ""]
    lines.append("Held-out MAE, 95 % bootstrap interval over cycles (ankle moment N·m/kg, "
                 "angles °):")
    lines.append("")
    lines.append("| held out | BC ankle moment | phase-mean ankle moment | GMR hip | GMR knee | "
                 "GMR ankle |")
    lines.append("|---|---|---|---|---|---|")
    sets = {**{f"LOCO {k}": v for k, v in doc["leave_one_cycle_out"].items()},
            **{k: v for k, v in doc["cross_lab"].items()}}
    for k, ev in sets.items():
        m = ev["mae"]
        cells = [_ci(m["bc"][ACTION_NAME]["mae"]), _ci(m["phase_mean"][ACTION_NAME]["mae"])]
        cells += [_ci(m["gmr"][n]["mae"], 180.0 / math.pi) for n in ANGLE_NAMES]
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Share of held-out samples inside the GMR's ±2σ (nominal 95.4 %):")
    lines.append("")
    lines.append("| held out | hip | knee | ankle |")
    lines.append("|---|---|---|---|")
    for k, ev in sets.items():
        c = ev["gmr_coverage_2sd"]
        lines.append(f"| {k} | " + " | ".join(_ci(c[n], 100.0) + " %" for n in ANGLE_NAMES)
                     + " |")
    lines.append("")
    for k, r in doc["replay"].items():
        gates = ", ".join(f"{g['name']} {'passed' if g['passed'] else 'FAILED'}"
                          for g in r["gates"])
        lines.append(f"- gait replay, BC trained on {k}: {gates}")
    if short:
        return lines
    lines += ["", "## Against Winter's natural-cadence mean ± SD", "",
              "| lab | signal | samples inside ±1 SD | RMS of (lab mean − Winter mean) | "
              "lab's own SD (mean) | Winter's SD (mean) | GMR σ (mean) |",
              "|---|---|---|---|---|---|---|"]
    for lab, by in doc["normative"].items():
        for name, e in by.items():
            s, u = _scale(name)
            gsd = f"{e['gmr_sd_mean'] * s:.3g}{u}" if "gmr_sd_mean" in e else "–"
            lines.append(
                f"| {lab} | {name} | {_ci(e['inside_1sd'], 100.0)} % | "
                f"{e['rms_mean_difference'] * s:.3g}{u} | {e['own_sd_mean'] * s:.3g}{u} | "
                f"{e['winter_sd_mean'] * s:.3g}{u} | {gsd} |")
    lines += ["", "## Per side (lab A holds both legs' cycles)", ""]
    for k, ev in sets.items():
        for side, sub in ev.get("by_side", {}).items():
            m = sub["mae"]
            lines.append(f"- {k}, {side} cycles: BC {_ci(m['bc'][ACTION_NAME]['mae'])} N·m/kg, "
                         f"phase mean {_ci(m['phase_mean'][ACTION_NAME]['mae'])} N·m/kg; GMR "
                         + ", ".join(f"{n.split('_')[0]} {_ci(m['gmr'][n]['mae'], 180 / math.pi)}°"
                                     for n in ANGLE_NAMES))
    lines += ["", "## Per phase (10 % bins), held-out MAE", ""]
    for k, ev in sets.items():
        lines.append(f"- {k}, BC ankle moment: " + "; ".join(
            f"{p['phase_pct'][0]}–{p['phase_pct'][1]} % {_ci(p)}"
            for p in ev["mae"]["bc"][ACTION_NAME]["per_phase"]))
    lines += ["", f"Configuration: {doc['config']}; seed {doc['seed']}.", ""]
    for k, v in doc["figures"].items():
        lines.append(f"![{k}]({Path(v).name})")
    return lines
