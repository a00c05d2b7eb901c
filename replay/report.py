"""Validation reports on disk: ``report.json`` + ``report.md`` + PNG plots.

For a closed-loop :class:`~replay.validate.ValidationReport` (the figures of
papers/offline-policy-iteration-knee-prosthesis.txt):

- ``errors.png`` (Fig. 4): per-phase peak error (°) and duration error (% of the cycle) over the
  updates, one line per episode, the tolerance band shaded and the convergence deadline marked;
- ``impedance.png`` (Fig. 5): the 12 impedance parameters over the updates (K in N·m/°, B in
  N·m·s/°, θe in °, as the paper reports them) with the safe range;
- ``knee.png`` (Fig. 3): knee angle over the normalised cycle before (update 0) and after tuning
  (last update) per episode, against Winter's normative curve (mean ± SD) and the target points.

For an :class:`~replay.open_loop.OpenLoopReport`: ``actions.png`` (predicted vs logged per action
dimension, MAE bars). ``report.json`` always has a top-level ``passed`` and a ``gates`` list, the
policy artifact sha256, the dataset hash (open loop), seeds, config and toolkit version.

Every file is written atomically (temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata._atomic import atomic_write
from gaitdata.knee import ACTION_NAMES, PHASES, normative_knee_curve, target_points
from replay.gates import table_i_box

__all__ = ["markdown", "write_report"]

_PHASE_TITLES = {
    "STF": "stance flexion (STF)",
    "STE": "stance extension (STE)",
    "SWF": "swing flexion (SWF)",
    "SWE": "swing extension (SWE)",
}
_RAD_PER_DEG = math.pi / 180.0


def _atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    atomic_write(path, write)


def _subjects_text(cfg: dict[str, Any]) -> str:
    """Who walked the episodes: one simulated subject repeated, or several."""
    ids = cfg.get("subjects")
    if not ids:
        return "simulated subjects"
    if len(set(ids)) == 1:
        return f"all walked by simulated subject {ids[0]}"
    return "simulated subjects " + ", ".join(str(i) for i in ids)


def _write_text(path: Path, text: str) -> None:
    path.write_text(text, encoding="utf-8")


def write_report(report: Any, out_dir: str | Path) -> dict[str, Path]:
    """Write ``report`` (closed-loop or open-loop) into ``out_dir``; returns name -> path.

    Keys: ``json``, ``markdown`` and one per plot (``errors``, ``impedance``, ``knee`` for closed
    loop; ``actions`` for open loop).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    plots: dict[str, Path] = {}
    if report.kind == "closed_loop":
        plots["errors"] = out / "errors.png"
        _atomic_write(plots["errors"], lambda p: _plot_errors(report, p))
        plots["impedance"] = out / "impedance.png"
        _atomic_write(plots["impedance"], lambda p: _plot_impedance(report, p))
        plots["knee"] = out / "knee.png"
        _atomic_write(plots["knee"], lambda p: _plot_knee(report, p))
    else:
        plots["actions"] = out / "actions.png"
        _atomic_write(plots["actions"], lambda p: _plot_actions(report, p))
    paths = {"json": out / "report.json", "markdown": out / "report.md", **plots}
    text = report.to_json()
    _atomic_write(paths["json"], lambda p: _write_text(p, text + "\n"))
    md = markdown(report, {k: v.name for k, v in plots.items()})
    _atomic_write(paths["markdown"], lambda p: _write_text(p, md))
    return paths


# ------------------------------------------------------------------------------------- markdown


def markdown(report: Any, plots: dict[str, str] | None = None) -> str:
    """The Markdown summary of a report (``plots``: name -> relative file name to embed)."""
    if report.kind == "closed_loop":
        return _md_closed(report, plots or {})
    return _md_open(report, plots or {})


def _md_gate_table(report: Any) -> list[str]:
    lines = ["| gate | result | violations | what it checks |", "|---|---|---|---|"]
    for g in report.gates:
        lines.append(
            f"| `{g.name}` | {'pass' if g.passed else '**FAIL**'} | {len(g.violations)} | "
            f"{g.description} |"
        )
    return lines


def _md_failures(report: Any, per_gate: int = 5) -> list[str]:
    out: list[str] = []
    for g in report.failed_gates:
        out.append(f"- **{g.name}** ({len(g.violations)} violations), first ones:")
        out.extend(f"  - {v.message}" for v in g.violations[:per_gate])
    return out


def _md_closed(report: Any, plots: dict[str, str]) -> str:
    t = report.trajectories
    cfg = report.config
    g = cfg["gates"]
    verdict = (
        "PASSED — every safety gate passed"
        if report.passed
        else ("FAILED — " + ", ".join(x.name for x in report.failed_gates))
    )
    lines = [
        "# Closed-loop validation report",
        "",
        f"**{verdict}**",
        "",
        f"Policy `{report.policy.get('path') or report.policy.get('learner')}` "
        f"({report.policy.get('learner')}), sha256 `{report.policy.get('sha256')}`.",
        f"Simulator `{cfg['sim']['name']}`: {t.n_episodes} episodes ({_subjects_text(cfg)}, each "
        f"from its own initial impedance set, {cfg['initial']}), {t.n_updates} impedance updates "
        f"of {cfg['sim']['cycles_per_update']} gait cycles each. Success band: peak error within "
        f"±{g['tolerance_peak_deg']:g}°, duration error within ±{g['tolerance_duration_pct']:g} % "
        f"of the cycle, entered by update {g['converge_within']} and kept to update "
        f"{g['total_updates']}.",
        "",
        "## Safety gates",
        "",
        *_md_gate_table(report),
        "",
    ]
    if not report.passed:
        lines += ["## What failed", "", *_md_failures(report), ""]
    conv = report.gate("convergence").metrics["updates_to_converge"]
    lines += [
        "## Episodes",
        "",
        "Errors per phase before (update 0) and after (last update): peak in degrees, duration in "
        "percent of the gait cycle.",
        "",
        "| episode | in band from update | "
        + " | ".join(f"{p} peak ° | {p} dur %" for p in PHASES)
        + " |",
        "|---|---|" + "---|---|" * len(PHASES),
    ]
    for e in range(t.n_episodes):
        x0 = _report_units(t.errors[e, 0])
        xf = _report_units(t.errors[e, -1])
        cells = " | ".join(f"{x0[j]:+.2f} → {xf[j]:+.2f}" for j in range(8))
        lines.append(f"| {e} | {conv[e] if conv[e] is not None else 'never'} | {cells} |")
    kmin = report.gate("knee_range_of_motion").metrics
    tq = report.gate("torque_limit").metrics
    lines += [
        "",
        f"Knee range over all cycles: {_fmt(kmin.get('knee_min_deg'))}° … "
        f"{_fmt(kmin.get('knee_max_deg'))}° (allowed {g['knee_rom_deg'][0]:g}° … "
        f"{g['knee_rom_deg'][1]:g}°). Peak knee torque {_fmt(tq.get('peak_torque_nm'))} N·m "
        f"(limit {tq.get('limit_nm'):g} N·m).",
        "",
    ]
    if plots:
        lines += ["## Plots", ""]
        captions = {
            "errors": "Per-phase peak and duration errors over the updates, tolerance band shaded "
            "(paper Fig. 4).",
            "impedance": "Impedance parameters over the updates, safe range dashed (paper Fig. 5).",
            "knee": "Knee angle over the gait cycle before and after tuning, with the normative "
            "curve and the target points (paper Fig. 3).",
        }
        for k, name in plots.items():
            lines += [f"![{k}]({name})", "", f"*{captions.get(k, k)}*", ""]
    lines += _md_provenance(report)
    return "\n".join(lines) + "\n"


def _md_open(report: Any, plots: dict[str, str]) -> str:
    verdict = (
        "PASSED" if report.passed else "FAILED — " + ", ".join(g.name for g in report.failed_gates)
    )
    lines = [
        "# Open-loop replay report",
        "",
        f"**{verdict}**",
        "",
        f"Policy `{report.policy.get('path') or report.policy.get('learner')}`, sha256 "
        f"`{report.policy.get('sha256')}`; dataset `{report.dataset.get('path')}`, sha256 "
        f"`{report.dataset.get('sha256')}`. Mode `{report.mode}`: {report.n_samples} logged "
        "states, each policy action compared with the logged one (error = predicted − logged).",
        "",
        "## Gates",
        "",
        *_md_gate_table(report),
        "",
    ]
    if not report.passed:
        lines += ["## What failed", "", *_md_failures(report), ""]
    lines += [
        "## Action errors",
        "",
        "| action | MAE | RMSE | max abs error | bias | n |",
        "|---|---|---|---|---|---|",
    ]
    for n in report.action_names:
        m = report.metrics[n]
        lines.append(
            f"| `{n}` | {m['mae']:.4g} | {m['rmse']:.4g} | {m['max_abs_error']:.4g} | "
            f"{m['bias']:+.4g} | {m['n']} |"
        )
    if report.per_phase and report.mode == "frame":
        lines += [
            "",
            "## Per FSM phase (MAE)",
            "",
            "| phase | " + " | ".join(f"`{n}`" for n in report.action_names) + " |",
            "|---|" + "---|" * len(report.action_names),
        ]
        for p, d in report.per_phase.items():
            lines.append(
                f"| {p} | " + " | ".join(f"{d[n]['mae']:.4g}" for n in report.action_names) + " |"
            )
    lines.append("")
    for k, name in plots.items():
        lines += [f"![{k}]({name})", ""]
    lines += _md_provenance(report)
    return "\n".join(lines) + "\n"


def _md_provenance(report: Any) -> list[str]:
    lines = ["## Provenance", "", f"- gaitdata {report.toolkit_version}"]
    demo = (getattr(report, "config", None) or {}).get("demo")
    if demo:
        lines.append(
            f"- `gait demo`: trained on {demo['sessions']} simulated sessions of subject "
            f"{demo.get('subject', '?')} (seed "
            f"{demo['training_seed']}), validated from initial sets of seed "
            f"{demo['validation_seed']}; closest initial set to any logged training impedance: "
            f"{_fmt_frac(demo.get('initial_sets_min_distance_to_training'))} of the safe range"
        )
    if getattr(report, "seeds", None):
        lines.append("- seeds: " + ", ".join(f"{k} = {v}" for k, v in report.seeds.items()))
    lines.append(f"- policy sha256: `{report.policy.get('sha256')}`")
    ds = getattr(report, "dataset", None)
    if ds:
        role = ds.get("role", "replayed data")
        lines.append(f"- dataset `{ds.get('path')}` ({role}): sha256 `{ds.get('sha256')}`")
    lines.append(f"- wall time: {report.elapsed_s:.2f} s")
    lines.append("- full configuration and every violation: `report.json`")
    return lines


def _fmt_frac(v: Any) -> str:
    return "n/a" if v is None else f"{100 * v:.1f} %"


def _fmt(v: Any) -> str:
    return "n/a" if v is None else f"{v:.1f}"


def _report_units(x: Any) -> Any:
    y = np.array(x, dtype=np.float64, copy=True)
    y[0::2] = np.degrees(y[0::2])
    y[1::2] = 100.0 * y[1::2]
    return y


# ------------------------------------------------------------------------------------- plots


def _episode_colors(n: int) -> list[Any]:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def _plot_errors(report: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    t = report.trajectories
    g = report.config["gates"]
    err = np.empty_like(t.errors)  # (E, U+1, 8) in degrees / percent
    err[..., 0::2] = np.degrees(t.errors[..., 0::2])
    err[..., 1::2] = 100.0 * t.errors[..., 1::2]
    k = np.arange(t.n_updates + 1)
    colors = _episode_colors(t.n_episodes)
    fig, axes = plt.subplots(2, 4, figsize=(15, 6.5), sharex=True, constrained_layout=True)
    tols = (g["tolerance_peak_deg"], g["tolerance_duration_pct"])
    for r, (label, tol) in enumerate(
        zip(("peak error (°)", "duration error (% of cycle)"), tols, strict=True)
    ):
        for c, p in enumerate(PHASES):
            ax = axes[r, c]
            ax.axhspan(
                -tol,
                tol,
                color="tab:green",
                alpha=0.12,
                lw=0,
                label="tolerance band" if (r, c) == (0, 0) else None,
            )
            ax.axhline(0.0, color="0.5", lw=0.6)
            ax.axvline(
                g["converge_within"],
                color="0.3",
                ls=":",
                lw=1.0,
                label=f"deadline (update {g['converge_within']})" if (r, c) == (0, 0) else None,
            )
            for e in range(t.n_episodes):
                ax.plot(
                    k,
                    err[e, :, 2 * c + r],
                    "-o",
                    ms=2.5,
                    lw=1.3,
                    color=colors[e],
                    label=f"episode {e}" if (r, c) == (0, 0) else None,
                )
            if r == 0:
                ax.set_title(_PHASE_TITLES[p])
            if c == 0:
                ax.set_ylabel(label)
            if r == 1:
                ax.set_xlabel("impedance update")
            ax.grid(alpha=0.3)
            lim = max(
                2.5 * tol,
                float(np.nanmax(np.abs(err[:, :, 2 * c + r]))) * 1.1
                if np.isfinite(err[:, :, 2 * c + r]).any()
                else 2.5 * tol,
            )
            ax.set_ylim(-lim, lim)
    fig.legend(loc="outside lower center", ncol=min(t.n_episodes + 2, 8), frameon=False)
    verdict = "passed" if report.gate("convergence").passed else "FAILED"
    fig.suptitle(f"Per-phase errors over impedance updates — convergence gate {verdict}")
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def _plot_impedance(report: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    t = report.trajectories
    safe = np.asarray(report.config["sim"]["safe_range"], dtype=np.float64)
    k = np.arange(t.n_updates + 1)
    colors = _episode_colors(t.n_episodes)
    # display units of the paper: K in N·m/deg, B in N·m·s/deg, θe in deg
    to_disp = np.tile([_RAD_PER_DEG, _RAD_PER_DEG, 1.0 / _RAD_PER_DEG], 4)
    rows = ("stiffness K (N·m/°)", "damping B (N·m·s/°)", "equilibrium θe (°)")
    fig, axes = plt.subplots(3, 4, figsize=(15, 8.5), sharex=True, constrained_layout=True)
    for c, p in enumerate(PHASES):
        for r in range(3):
            j = 3 * c + r
            ax = axes[r, c]
            for e in range(t.n_episodes):
                ax.plot(
                    k,
                    t.impedance[e, :, j] * to_disp[j],
                    "-",
                    lw=1.4,
                    color=colors[e],
                    label=f"episode {e}" if (r, c) == (0, 0) else None,
                )
            for b in safe[j] * to_disp[j]:
                ax.axhline(
                    b,
                    color="tab:red",
                    ls="--",
                    lw=0.8,
                    label="safe range"
                    if (r, c) == (0, 0) and b == safe[j, 0] * to_disp[j]
                    else None,
                )
            if r == 0:
                ax.set_title(_PHASE_TITLES[p])
            if c == 0:
                ax.set_ylabel(rows[r])
            if r == 2:
                ax.set_xlabel("impedance update")
            ax.grid(alpha=0.3)
    fig.legend(loc="outside lower center", ncol=min(t.n_episodes + 1, 8), frameon=False)
    fig.suptitle("Impedance parameters over updates")
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def _plot_knee(report: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    t = report.trajectories
    n = t.n_episodes
    ncols = min(n, 3)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(5.2 * ncols, 4.2 * nrows),
        squeeze=False,
        sharey=True,
        constrained_layout=True,
    )
    tf, qm, qs = normative_knee_curve()
    tp = target_points()
    before = np.degrees(report.knee_before_rad)
    after = np.degrees(report.knee_after_rad)
    pct = np.linspace(0.0, 100.0, before.shape[1])
    for e in range(nrows * ncols):
        ax = axes[e // ncols, e % ncols]
        if e >= n:
            ax.axis("off")
            continue
        ax.fill_between(
            100 * tf,
            np.degrees(qm - qs),
            np.degrees(qm + qs),
            color="0.85",
            label="normative ±1 SD (Winter)",
        )
        ax.plot(100 * tf, np.degrees(qm), color="0.45", lw=1.0, label="normative mean")
        ax.plot(pct, before[e], "--", color="tab:orange", lw=1.8, label="before (update 0)")
        ax.plot(pct, after[e], "-", color="tab:blue", lw=1.8, label=f"after (update {t.n_updates})")
        ax.plot(100 * tp[:, 1], np.degrees(tp[:, 0]), "k*", ms=10, label="target points")
        for i, p in enumerate(PHASES):
            ax.annotate(
                p,
                (100 * tp[i, 1], np.degrees(tp[i, 0])),
                textcoords="offset points",
                xytext=(4, 6),
                fontsize=8,
            )
        x0 = _report_units(t.errors[e, 0])
        xf = _report_units(t.errors[e, -1])
        ax.set_title(
            f"episode {e}: max |peak error| {np.nanmax(np.abs(x0[0::2])):.1f}° → "
            f"{np.nanmax(np.abs(xf[0::2])):.1f}°",
            fontsize=10,
        )
        ax.set_xlabel("gait cycle (%) from heel strike")
        if e % ncols == 0:
            ax.set_ylabel("knee flexion (°)")
        ax.set_xlim(0, 100)
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=5, frameon=False)
    fig.suptitle("Knee angle over the gait cycle before and after tuning")
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def _plot_actions(report: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    names = report.action_names
    m = len(names)
    ncols = min(m, 4)
    nrows = math.ceil(m / ncols) + 1
    fig = plt.figure(figsize=(4.0 * ncols, 3.0 * nrows), constrained_layout=True)
    grid = fig.add_gridspec(nrows, ncols)
    ax_bar = fig.add_subplot(grid[0, :])
    # actions differ in units and size by orders of magnitude: show errors relative to a scale,
    # the Table I per-update bound for the knee impedance increments, else the logged action's SD
    if list(names) == list(ACTION_NAMES):
        scale = np.abs(table_i_box()).max(axis=1)
        ylabel = "error / Table I per-update bound"
    else:
        sd = np.nanstd(report.logged, axis=0)
        scale = np.where(sd > 0, sd, 1.0)
        ylabel = "error / SD of the logged action"
    mae = np.array([report.metrics[n]["mae"] for n in names]) / scale
    bias = np.array([report.metrics[n]["bias"] for n in names]) / scale
    xs = np.arange(m)
    ax_bar.bar(xs - 0.2, mae, width=0.4, label="MAE")
    ax_bar.bar(xs + 0.2, np.abs(bias), width=0.4, label="|bias|")
    ax_bar.set_xticks(xs, names, rotation=30, ha="right", fontsize=8)
    ax_bar.set_ylabel(ylabel)
    ax_bar.set_title(f"Open-loop action error on {report.n_samples} logged states ({report.mode})")
    ax_bar.legend()
    ax_bar.grid(alpha=0.3, axis="y")
    for j, n in enumerate(names):
        ax = fig.add_subplot(grid[1 + j // ncols, j % ncols])
        lo = float(np.nanmin([report.logged[:, j].min(), report.predicted[:, j].min()]))
        hi = float(np.nanmax([report.logged[:, j].max(), report.predicted[:, j].max()]))
        ax.plot([lo, hi], [lo, hi], color="0.6", lw=0.8)
        ax.plot(report.logged[:, j], report.predicted[:, j], ".", ms=3, alpha=0.6)
        ax.set_title(n, fontsize=8)
        ax.set_xlabel("logged", fontsize=8)
        ax.set_ylabel("predicted", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)
