"""Validation reports on disk: ``report.json`` + ``report.md`` + PNG plots.

For a closed-loop :class:`~replay.simulated.ValidationReport`, drawn from the problem spec's names
and units (for the knee: the figures of papers/offline-policy-iteration-knee-prosthesis.txt):

- the state plot (``errors.png`` for the knee, Fig. 4; ``state.png`` otherwise): every state
  dimension over the updates in display units, one line per episode, the tolerance band shaded and
  the convergence deadline marked; rows = state names, columns = the controller's phases;
- the settings plot (``impedance.png`` for the knee, Fig. 5; ``settings.png`` otherwise): every
  setting in force over the updates with the safe range;
- the simulator's own plots (the knee's ``knee.png``, Fig. 3: knee angle over the cycle before and
  after tuning against Winter's normative curve).

For an :class:`~replay.logged.OpenLoopReport`: ``actions.png`` (predicted vs logged per action
dimension, MAE bars). ``report.json`` always has a top-level ``passed`` and a ``gates`` list, the
policy artifact sha256, the dataset hash (open loop), seeds, config and toolkit version.

Every file is written atomically (temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.problems import Dim
from gaitdata.util import atomic_write

__all__ = ["markdown", "report_captions", "write_report"]


def report_captions(problem: str) -> dict[str, str]:
    """The captions a system registers for its report (hook ``<problem>.report_captions``, a dict):
    by plot role (``"state"``, ``"settings"``, or a plot's stem), ``"gate.<name>"`` a suffix of
    that gate's description, ``"action_bound"`` the name of the per-update bound; ``{}`` when the
    system registers none."""
    from gaitdata import registry

    own = registry.hook(problem, "report_captions")
    return {str(k): str(v) for k, v in dict(own or {}).items()}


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

    Keys: ``json``, ``markdown`` and one per plot (``state``/``settings`` and the simulator's own
    for closed loop — the knee's files keep the names errors.png, impedance.png, knee.png —;
    ``actions`` for open loop).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    plots: dict[str, Path] = {}
    if report.kind == "closed_loop":
        names = report.simulator.plot_names
        stem = names.get("state", "state")
        plots[stem] = out / f"{stem}.png"
        atomic_write(plots[stem], lambda p: _plot_state(report, p), suffix=".png")
        stem = names.get("settings", "settings")
        plots[stem] = out / f"{stem}.png"
        atomic_write(plots[stem], lambda p: _plot_settings(report, p), suffix=".png")
        plots.update(report.simulator.plots(report, out))
    else:
        plots["actions"] = out / "actions.png"
        atomic_write(plots["actions"], lambda p: _plot_actions(report, p), suffix=".png")
    paths = {"json": out / "report.json", "markdown": out / "report.md", **plots}
    text = report.to_json()
    atomic_write(paths["json"], lambda p: _write_text(p, text + "\n"))
    md = markdown(report, {k: v.name for k, v in plots.items()})
    atomic_write(paths["markdown"], lambda p: _write_text(p, md))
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


def _band_text(d: Dim, tol: float) -> str:
    unit = d.shown_unit
    sep = "" if unit == "°" else " "
    return f"±{round(tol * d.display_scale, 6):g}{'' if unit == '1' else sep + unit}"


def _md_closed(report: Any, plots: dict[str, str]) -> str:
    t = report.trajectories
    cfg = report.config
    spec = report.spec
    verdict = (
        "PASSED — every safety gate passed"
        if report.passed
        else ("FAILED — " + ", ".join(x.name for x in report.failed_gates))
    )
    band = ""
    if spec.tolerance is not None:
        parts = dict.fromkeys(
            f"{d.title} within {_band_text(d, float(tol))}"
            for d, tol in zip(spec.state, spec.tolerance, strict=True)
        )
        band = (
            f" Success band: {', '.join(parts)}, entered by update {spec.converge_within} and "
            f"kept to update {t.n_updates}."
        )
    ok = report.episode_passed()
    lines = [
        "# Closed-loop validation report",
        "",
        f"**{verdict}** ({sum(ok)} of {t.n_episodes} episodes passed every gate)",
        "",
        f"Policy `{report.policy.get('path') or report.policy.get('learner')}` "
        f"({report.policy.get('learner')}), sha256 `{report.policy.get('sha256')}`.",
        f"Simulator `{cfg['sim']['name']}` ({spec.description}): {t.n_episodes} episodes "
        f"({_subjects_text(cfg)}, each from its own initial setting, {cfg['initial']}"
        + (f", spread {cfg['spread']:g} of the safe range" if cfg.get("spread") else "")
        + f"), {t.n_updates} updates of {cfg['sim']['cycles_per_update']} cycles each.{band}",
        "",
        "## Safety gates",
        "",
        *_md_gate_table(report),
        "",
    ]
    if not report.passed:
        lines += ["## What failed", "", *_md_failures(report), ""]
    lines += _md_statistics(report.statistics())
    conv = report.updates_to_converge()
    head = " | ".join(f"{d.name} ({d.shown_unit})" for d in spec.state)
    lines += [
        "## Episodes",
        "",
        "State before (update 0) and after (last update), in display units.",
        "",
        f"| episode | passed | in band from update | {head} |",
        "|---|---|---|" + "---|" * spec.n_state,
    ]
    for e in range(t.n_episodes):
        x0 = [d.to_display(t.state[e, 0, j]) for j, d in enumerate(spec.state)]
        xf = [d.to_display(t.state[e, -1, j]) for j, d in enumerate(spec.state)]
        cells = " | ".join(f"{a:+.2f} → {b:+.2f}" for a, b in zip(x0, xf, strict=True))
        when = conv[e] if conv[e] >= 0 else "never"
        lines.append(f"| {e} | {'yes' if ok[e] else '**no**'} | {when} | {cells} |")
    lines.append("")
    lines += report.simulator.markdown(report)
    if plots:
        lines += ["## Plots", ""]
        state_stem = report.simulator.plot_names.get("state", "state")
        settings_stem = report.simulator.plot_names.get("settings", "settings")
        own = report_captions(spec.name)
        captions = {
            k: v for k, v in own.items() if k not in ("state", "settings") and "." not in k
        }
        captions[state_stem] = own.get(
            "state", "The state over the updates, tolerance band shaded, deadline dotted."
        )
        captions[settings_stem] = own.get(
            "settings", "The settings in force over the updates, safe range dashed."
        )
        for k, name in plots.items():
            lines += [f"![{k}]({name})", "", f"*{captions.get(k, k)}*", ""]
    lines += _md_provenance(report)
    return "\n".join(lines) + "\n"


def _num(v: Any, fmt: str = ".4g") -> str:
    return "n/a" if v is None else format(v, fmt)


def _md_statistics(st: dict[str, Any]) -> list[str]:
    """Pass rates with intervals, the requirement trace and the per-episode metric intervals."""
    rates = st["pass_rates"]
    iv0 = rates["overall"]["interval"]
    level = f"{100 * iv0['confidence']:g} %"
    lines = [
        "## Pass rates",
        "",
        f"Episodes passing, with the {level} {iv0['method']} interval of the rate.",
        "",
        f"| gate | passed | rate | {level} interval |",
        "|---|---|---|---|",
    ]
    rows = [("**overall**", rates["overall"]), *((f"`{k}`", v) for k, v in rates["gates"].items())]
    for name, r in rows:
        iv = r["interval"]
        lines.append(
            f"| {name} | {r['passed']} / {r['episodes']} | {r['rate']:.3f} | "
            f"[{iv['low']:.3f}, {iv['high']:.3f}] |"
        )
    lines += [
        "",
        "## Requirement trace",
        "",
        "Each gate as a requirement: its limit and where it comes from, the worst value measured "
        "over every episode, the margin to the limit (negative: breached) and where it occurred.",
        "",
        "| requirement | result | limit | source | worst (what) | margin | episode | update |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for q in st["requirements"]:
        u = q.get("unit")
        unit = "" if u in (None, "1", "") else (u if u == "°" else f" {u}")
        worst = (
            f"{_num(q['worst_value'])}{unit} ({q['what']})" if q["worst_value"] is not None
            else "n/a"
        )
        margin = "n/a" if q["margin"] is None else f"{q['margin']:+.4g}{unit}"
        if q.get("margin_fraction") is not None:
            margin += f" ({100 * q['margin_fraction']:+.1f} %)"
        lines.append(
            f"| `{q['name']}` | {'pass' if q['passed'] else '**FAIL**'} | "
            f"{q['limit'].replace('|', chr(92) + '|')} | "
            f"{q['source']} | {worst} | {margin} | {_num(q['episode'], 'd')} | "
            f"{_num(q['update'], 'd')} |"
        )
    meth = st["metric_intervals_method"]
    lines += [
        "",
        "## Per-episode metrics",
        "",
        f"Mean over episodes with its {level} percentile-bootstrap interval ({meth['resamples']} "
        f"resamples of the episodes, seed {meth['seed']}); margin fractions are the margin to "
        "the gate's limit over the limit's scale (see `requirements` in report.json).",
        "",
        f"| metric | unit | mean | {level} interval | episodes |",
        "|---|---|---|---|---|",
    ]
    for name, m in st["metric_intervals"].items():
        iv = m["mean"]
        lines.append(
            f"| `{name}` | {m['unit']} | {_num(iv['estimate'])} | "
            f"[{_num(iv['low'])}, {_num(iv['high'])}] | {m['episodes_measured']} |"
        )
    lines.append("")
    return lines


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
    demo = report.config.get("demo")
    if demo:
        lines.append(
            f"- `gait demo`: trained on {demo['sessions']} simulated sessions of subject "
            f"{demo.get('subject', '?')} (seed "
            f"{demo['training_seed']}), validated from initial sets of seed "
            f"{demo['validation_seed']}; closest initial set to any logged training impedance: "
            f"{_fmt_frac(demo.get('initial_sets_min_distance_to_training'))} of the safe range"
        )
    if report.kind == "closed_loop":
        lines.append("- seeds: " + ", ".join(f"{k} = {v}" for k, v in report.seeds.items()))
    lines.append(f"- policy sha256: `{report.policy.get('sha256')}`")
    ds = report.dataset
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


# ------------------------------------------------------------------------------------- plots


def _episode_colors(n: int) -> list[Any]:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def _grid_figure(n_rows: int, n_cols: int, row_height: float) -> tuple[Any, Any]:
    """A figure of n_rows × n_cols panels sharing the update axis (rows: dims, columns: phases)."""
    import matplotlib.pyplot as plt

    return plt.subplots(
        n_rows,
        n_cols,
        figsize=(3.75 * n_cols + 0.5, row_height * n_rows),
        sharex=True,
        squeeze=False,
        constrained_layout=True,
    )


def _plot_state(report: Any, path: Path) -> None:
    """Every state dimension over the updates, band shaded, deadline dotted (knee: Fig. 4)."""
    import matplotlib.pyplot as plt

    t = report.trajectories
    spec = report.spec
    rows, cols, cell = spec.grid(spec.state)
    k = np.arange(t.n_updates + 1)
    colors = _episode_colors(t.n_episodes)
    fig, axes = _grid_figure(len(rows), len(cols), 3.25)
    first = True
    for (r, c), j in sorted(cell.items()):
        d = spec.state[j]
        ax = axes[r, c]
        x = d.to_display(t.state[:, :, j])
        tol = None if spec.tolerance is None else float(spec.tolerance[j]) * d.display_scale
        if tol is not None:
            ax.axhspan(
                -tol,
                tol,
                color="tab:green",
                alpha=0.12,
                lw=0,
                label="tolerance band" if first else None,
            )
            ax.axvline(
                spec.converge_within,
                color="0.3",
                ls=":",
                lw=1.0,
                label=f"deadline (update {spec.converge_within})" if first else None,
            )
        ax.axhline(0.0, color="0.5", lw=0.6)
        for e in range(t.n_episodes):
            ax.plot(
                k,
                x[e],
                "-o",
                ms=2.5,
                lw=1.3,
                color=colors[e],
                label=f"episode {e}" if first else None,
            )
        first = False
        if r == 0 and cols[c] is not None:
            ax.set_title(spec.phase_title(str(cols[c])))
        if c == 0:
            ax.set_ylabel(f"{d.title} ({d.shown_unit})")
        if r == len(rows) - 1:
            ax.set_xlabel("update")
        ax.grid(alpha=0.3)
        if tol is not None:
            fin = x[np.isfinite(x)]
            lim = max(2.5 * tol, float(np.abs(fin).max()) * 1.1 if fin.size else 2.5 * tol)
            ax.set_ylim(-lim, lim)
    fig.legend(loc="outside lower center", ncol=min(t.n_episodes + 2, 8), frameon=False)
    title = f"{spec.name}: state over updates"
    if report.has_gate("convergence"):
        title += " — convergence gate " + (
            "passed" if report.gate("convergence").passed else "FAILED"
        )
    fig.suptitle(title)
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def _plot_settings(report: Any, path: Path) -> None:
    """Every setting in force over the updates with the safe range (knee: Fig. 5)."""
    import matplotlib.pyplot as plt

    t = report.trajectories
    spec = report.spec
    dims = spec.setting_dims
    rows, cols, cell = spec.grid(dims)
    safe = spec.safe_range
    k = np.arange(t.n_updates + 1)
    colors = _episode_colors(t.n_episodes)
    fig, axes = _grid_figure(len(rows), len(cols), 2.85)
    first = True
    for (r, c), j in sorted(cell.items()):
        d = dims[j]
        ax = axes[r, c]
        for e in range(t.n_episodes):
            ax.plot(
                k,
                d.to_display(t.settings[e, :, j]),
                "-",
                lw=1.4,
                color=colors[e],
                label=f"episode {e}" if first else None,
            )
        if safe is not None:
            for i, b in enumerate(safe[j]):
                ax.axhline(
                    float(d.to_display(b)),
                    color="tab:red",
                    ls="--",
                    lw=0.8,
                    label="safe range" if first and i == 0 else None,
                )
        first = False
        if r == 0 and cols[c] is not None:
            ax.set_title(spec.phase_title(str(cols[c])))
        if c == 0:
            ax.set_ylabel(f"{d.title} ({d.shown_unit})")
        if r == len(rows) - 1:
            ax.set_xlabel("update")
        ax.grid(alpha=0.3)
    fig.legend(loc="outside lower center", ncol=min(t.n_episodes + 1, 8), frameon=False)
    fig.suptitle(f"{spec.name}: settings over updates")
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
    # the problem's per-update bound when the actions are a registered problem's, else the logged
    # action's SD
    from replay.logged import problem_for_actions

    spec = problem_for_actions(list(names))
    if spec is not None and spec.action_bounds is not None:
        scale = np.abs(spec.action_bounds).max(axis=1)
        bound = report_captions(spec.name).get("action_bound", "per-update bound")
        ylabel = f"error / {bound}"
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
