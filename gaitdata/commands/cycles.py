"""``gait cycles DATASET``: gait cycles per episode (heel strike / toe off, durations, errors)."""

from __future__ import annotations

import argparse
from typing import Any

HELP = "segment a dataset into gait cycles (events, FSM phases, a system's per-cycle metrics)"
DESCRIPTION = """\
Segment every episode of a dataset into gait cycles (heel strike to the next heel strike of the
same foot) and print, per episode and side, each cycle's heel-strike and toe-off times in seconds
from the episode start, its duration and stance fraction, then per side the mean ± SD of stride
time, cadence, stance fraction, step time, double support (and stride length / speed with --speed
or --heel) and their symmetry indices (with --json: every column of the cycle table, i.e. also
each FSM phase's start and share of the cycle, by the phase names of the mapping's [fsm] codes,
the action in force, the spatiotemporal and target.* columns; and the keys warnings, sides,
symmetry_index_pct and target).

Sides: an event or a feature has the side its mapping declares, else the one its name says
(left / right / _l / _r), else none. Events of both sides (heel_strike_left / heel_strike_right)
are both segmented; each side's metrics use that side's knee, never the other one's; a metric that
needs a side the events do not give is refused naming the candidates. Cycles that look like
standing (longer than 2.5 s or > 90 % stance) are left out and cycles that look like steps (half a
stride: contacts alternating between the feet) are flagged, with a warning (also in --json).

--problem NAME adds what that system knows (`gait replay --list-sims` lists the systems): its
phases name the FSM codes 0, 1, ... when the mapping declares none, its hooks add FSM phases from
the kinematics when no state is logged and its per-cycle metrics (e.g. --problem knee-fsm: the
per-phase control points and the peak and duration errors against Winter's target points).

Events come from logged events (--events, or the dataset's `heel_strike` events when present,
or `heel_strike_left` / `heel_strike_right`), else from a contact signal (--contact, a load /
force feature; threshold with hysteresis), else from a gyroscope (--gyro) or the knee angle
(kinematic fallbacks). Logged events that cover only some strides (cycle durations spread far
beyond normal, or far fewer events than strides in the contact signal) are replaced by the
contact signal, with a warning (`event_source` in --json says which was used); when no contact
signal can replace them, the command refuses (exit 2). One dimension of a vector
feature is named `feature.dim`, e.g. observation.state.load_z.

Targets: each cycle of a joint angle (--feature, default the side's knee angle) is measured
against a normative band (--target: Winter's curve of that joint by default, or a CSV / JSON with
mean and SD or lower / upper per percent of cycle); the target's declared unit is converted
(deg <-> rad) or refused; target.* columns give the RMS error over the cycle, stance and swing, the
mean error and the fraction outside the band, and --json's target says which target was used.
--plot draws each side's mean ± SD over the normalised cycle (0-100 %) with the target's band.

examples:
  gait cycles data/knee
  gait cycles data/knee --contact observation.state.load_z --threshold 0.1 --json
  gait cycles data/knee --problem knee-fsm --json
  gait cycles data/knee --plot knee.png --feature observation.state.knee_angle
  gait cycles data/lab --events heel_strike_right --target normative.json --json
  gait cycles data/lab --speed 1.2 --plot hip.png --feature observation.state.hip_angle_left_rad
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", metavar="DATASET", help="a LeRobot v3.0 dataset folder")
    p.add_argument(
        "--contact",
        metavar="FEATURE",
        default=None,
        help="contact signal (load cell / force / insole), e.g. observation.state.load_z",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="X",
        help="contact threshold: a fraction (0-1) of body weight (episode mass_kg) or of "
        "the signal's range above its baseline, or an absolute level (>= 1) in its units",
    )
    p.add_argument(
        "--sign",
        choices=("1", "-1", "auto"),
        default="auto",
        help="1 when loading makes the contact signal larger, -1 when smaller (e.g. a plate's "
        "raw Fz); auto (default): decided from the signal's flat unloaded level",
    )
    p.add_argument(
        "--events",
        metavar="NAME",
        default=None,
        help="use logged events NAME (e.g. heel_strike) instead of detecting them",
    )
    p.add_argument(
        "--gyro",
        metavar="FEATURE",
        default=None,
        help="sagittal gyroscope rate of a foot/shank IMU (kinematic fallback; --sign -1 when "
        "the swing rotation is positive)",
    )
    p.add_argument(
        "--knee",
        metavar="FEATURE",
        default=None,
        help="knee flexion angle in rad (default: a dimension named like knee…angle)",
    )
    p.add_argument(
        "--fsm",
        metavar="FEATURE",
        default=None,
        help="logged FSM state feature; its codes are the mapping's [fsm] codes when the "
        "dataset was ingested with one (default: the [fsm] feature), else the --problem's phases "
        "0, 1, ..., else each code names its own phase; a value that is no code is refused",
    )
    p.add_argument(
        "--problem",
        metavar="NAME",
        default=None,
        help="a registered problem whose phases, FSM-from-kinematics and per-cycle metrics to "
        "use (e.g. knee-fsm); default none: cycles, durations and FSM phases only",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", default=None, help="write a mean ± SD cycle plot")
    p.add_argument(
        "--feature",
        metavar="F",
        default=None,
        help="feature (or feature.dim) to plot; default the knee angle",
    )
    p.add_argument(
        "--target",
        metavar="FILE",
        default=None,
        help="normative target over the cycle: a CSV or JSON with mean and SD (or lower / "
        "upper) per percent of cycle, any joint and side, units declared; or winter, "
        "winter-slow, winter-fast (default: Winter's curve of the feature's joint)",
    )
    p.add_argument(
        "--target-curve",
        metavar="NAME",
        default=None,
        help="the target's curve to use when several fit the feature",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        metavar="M_S",
        help="treadmill belt speed in m/s, for step / stride length (default: the episode "
        "metadata treadmill_speed_m_s or speed_m_s)",
    )
    p.add_argument(
        "--heel",
        metavar="FEATURE",
        default=None,
        help="a heel marker's position along the walking direction (m) of one side, "
        "feature.dim; the other side's by its side word: overground step / stride length",
    )
    p.add_argument(
        "--points",
        type=int,
        default=101,
        metavar="N",
        help="points per normalised cycle in the plot (default 101)",
    )


def _unit_of(ds: Any, name: str) -> str | None:
    """The unit the dataset records for ``name`` (a feature or ``feature.dim``), if any."""
    for feat, spec in ds.features.items():
        units = spec.get("unit")
        names = spec.get("names") or []
        if units is None:
            continue
        units = units if isinstance(units, list) else [units] * max(len(names), 1)
        if name == feat and len(set(units)) == 1:
            return str(units[0])
        if name.startswith(feat + ".") and name[len(feat) + 1 :] in names:
            return str(units[names.index(name[len(feat) + 1 :])])
    return None


def _side_feature(ds: Any, feature: str, side: str | None) -> str | None:
    """``feature`` for one side's cycles: itself when it has that side (or none), else the same
    name with the side word swapped when the dataset has it, else ``None`` (never the other
    side's signal)."""
    from gaitdata.gait.sides import dataset_dims, side_of, with_side

    fside = side_of(ds, feature)
    if side is None or fside is None or fside == side:
        return feature
    swapped = with_side(feature, side)
    return swapped if swapped in dataset_dims(ds) or swapped in ds.features else None


def _targets(
    ds: Any, cyc: Any, args: argparse.Namespace, n: int
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Per side: the feature measured against the target, its normalised cycles and the band
    (converted to its unit); and the ``target`` object of ``--json``. Adds the ``target.*``
    columns (:data:`gaitdata.gait.bands.BAND_ERROR_COLUMNS`) to ``cyc`` in place."""
    import numpy as np

    from gaitdata.gait import cycle_curves
    from gaitdata.gait.bands import band_errors, band_for, convert_band, load_bands

    knees = cyc.attrs.get("knee_by_side", {}) if len(cyc) else {}
    sides = [None if s is None or s != s else str(s) for s in cyc["side"].unique()] if len(
        cyc) else []
    per_side: dict[str, Any] = {}
    info: dict[str, Any] = {}
    bands = None
    spec = args.target
    for side in sides:
        key = str(side)
        base = args.feature or args.knee or knees.get(key)
        if base is None:
            continue
        feature = _side_feature(ds, base, side)
        if feature is None:
            continue
        rows = (cyc["side"].isna() if side is None else cyc["side"] == side).to_numpy()
        sub = cyc[rows]
        curves = cycle_curves(ds, sub, feature, n)
        band = None
        want = spec or ("winter" if any(j in feature.lower() for j in ("hip", "knee", "ankle"))
                        else None)
        if want is not None:
            bands = bands if bands is not None else load_bands(want)
            band = convert_band(band_for(bands, feature, args.target_curve),
                                _unit_of(ds, feature), feature)
            errs = band_errors(curves, band, sub["stance_fraction"].to_numpy(dtype=np.float64))
            for col, v in errs.items():
                cyc.loc[rows, f"target.{col}"] = v
            info[key] = {"feature": feature, "unit": _unit_of(ds, feature), **band.describe()}
        per_side[key] = (feature, curves, band)
    return per_side, info


def _plot(ds: Any, per_side: dict[str, Any], path: str, n: int) -> int:
    """Mean ± SD of each side's feature over the normalised cycles, with the target's band,
    written atomically; returns the number of cycles drawn."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from gaitdata.errors import ConfigError
    from gaitdata.gait.sides import strip_side

    drawn = {k: v for k, v in per_side.items() if v[1].shape[0]}
    if not drawn:
        raise ConfigError(f"{ds.root}: no complete gait cycle to plot")
    pct = np.linspace(0.0, 100.0, n)
    fig, ax = plt.subplots(figsize=(7, 4))
    total = 0
    units = set()
    shown_bands: set[str] = set()
    for side, (feature, arr, band) in drawn.items():
        label = feature if side == "None" else f"{side}: {feature}"
        mean, sd = np.nanmean(arr, axis=0), np.nanstd(arr, axis=0)
        ax.fill_between(pct, mean - sd, mean + sd, alpha=0.25)
        ax.plot(pct, mean, label=f"{label} (mean ± SD of {arr.shape[0]} cycles)")
        total += int(arr.shape[0])
        units.add(_unit_of(ds, feature))
        if band is not None and band.name not in shown_bands:
            shown_bands.add(band.name)
            m, lo, hi = band.on_grid(n)
            if lo is not None and hi is not None:
                ax.fill_between(pct, lo, hi, color="0.6", alpha=0.3,
                                label=f"target band: {band.name}")
            ax.plot(pct, m, "k--", label=f"target: {band.name}")
    ax.set_xlabel("gait cycle (%)")
    names = sorted({v[0] for v in drawn.values()})
    unit = units.pop() if len(units) == 1 else None
    ylab = names[0] if len(names) == 1 else strip_side(names[0].rsplit(".", 1)[-1])
    ax.set_ylabel(f"{ylab} ({unit})" if unit else ylab)
    ax.legend(fontsize="small")
    fig.tight_layout()
    from gaitdata.util import atomic_write

    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100), suffix=".png")
    finally:
        plt.close(fig)
    return total


def _check_signal_options(ds: Any, args: argparse.Namespace) -> None:
    """One scalar signal per option: a vector feature must be narrowed to one dimension, and
    the threshold must be a finite non-negative number. All problems at once."""
    import math

    from gaitdata.errors import ConfigError

    problems = []
    for opt in ("contact", "gyro", "knee", "fsm", "feature"):
        name = getattr(args, opt)
        feat = ds.features.get(name) if name is not None else None
        if feat is None:
            continue  # a dimension "feature.dim" or unknown: the segmenter names the problem
        shape = list(feat.get("shape") or [1])
        if math.prod(shape) > 1:
            dims = feat.get("names") or [str(j) for j in range(math.prod(shape))]
            listed = ", ".join(f"{name}.{d}" for d in dims)
            problems.append(
                f"--{opt} {name}: a feature of {math.prod(shape)} dimensions; name one "
                f"dimension: {listed}"
            )
    t = args.threshold
    if t is not None and (not math.isfinite(t) or t < 0):
        problems.append(
            f"--threshold {t}: expected a fraction 0-1 of body weight / signal range, or an "
            "absolute level >= 1 in the signal's units"
        )
    if problems:
        raise ConfigError([f"{ds.root}: {p}" for p in problems])


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from gaitdata.commands._common import print_json, warn
    from gaitdata.errors import ConfigError
    from gaitdata.gait import segment
    from gaitdata.gait.spatiotemporal import side_summary
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(args.dataset)
    _check_signal_options(ds, args)
    speed = args.speed
    if speed is not None and not (np.isfinite(speed) and speed > 0):
        raise ConfigError(f"--speed {speed}: expected a belt speed > 0 in m/s")
    sign: float | str = args.sign if args.sign == "auto" else float(args.sign)
    cyc = segment(
        ds,
        contact=args.contact,
        threshold=args.threshold,
        knee=args.knee,
        fsm=args.fsm,
        events=args.events,
        sign=sign,
        gyro=args.gyro,
        problem=args.problem,
        speed_m_s=speed,
        heel=args.heel,
    )
    notes = list(cyc.attrs.get("event_notes", []))
    explicit = args.plot or args.target or args.feature
    try:
        per_side, target_info = _targets(ds, cyc, args, args.points)
    except ConfigError as err:
        if explicit:
            raise
        per_side, target_info = {}, {}
        notes.append(f"no errors against Winter's curve: {err.problems[0]}")
    plotted = None
    if args.plot:
        if not per_side:
            raise ConfigError(
                f"{ds.root}: --plot: no knee angle found for the cycles' side; name the "
                "feature with --feature"
            )
        plotted = _plot(ds, per_side, args.plot, args.points)
    keys = [
        "cycle",
        "start_frame",
        "end_frame",
        "heel_strike_s",
        "toe_off_s",
        "duration_s",
        "stance_fraction",
    ]
    episodes: list[dict[str, Any]] = []
    for ep in range(ds.num_episodes):
        rows = cyc[cyc["episode"] == ep] if len(cyc) else cyc
        episodes.append(
            {
                "episode": ep,
                "n_cycles": len(rows),
                "cycles": [
                    {k: r[k] for k in (rows.columns if args.json else [*keys, "side"])}
                    for r in rows.to_dict("records")
                ],
            }
        )
    source = cyc.attrs.get("event_source", "")
    for note in notes:
        warn("cycles", note)
    summ = side_summary(cyc)
    if args.json:
        print_json(
            {
                "dataset": str(ds.root),
                "fps": ds.fps,
                "event_source": source,
                "n_cycles": len(cyc),
                "episodes": episodes,
                "plot": args.plot,
                "warnings": notes,
                "sides": summ["sides"],
                "symmetry_index_pct": summ["symmetry_index_pct"],
                "target": target_info,
                "problem_target": (
                    f"{args.problem}'s own target (its per-phase metrics; --target does not "
                    "change them)" if args.problem else None
                ),
            }
        )
        return 0
    print(
        f"{ds.root}: {len(cyc)} gait cycles in {ds.num_episodes} episodes "
        f"(events: {source}, {ds.fps} fps)"
    )
    if len(cyc) == 0:
        warn(
            "cycles",
            f"{ds.root}: no complete gait cycle found (events: {source or 'none'}); check the "
            "signal with `gait info`, or try --threshold / --sign, --events or another --contact",
        )
    for e in episodes:
        print(f"episode {e['episode']}: {e['n_cycles']} cycles")
        if e["cycles"]:
            print("  side   cycle  heel_strike_s  toe_off_s  duration_s  stance_%")
        for c in e["cycles"]:
            st = c.get("stance_fraction", float("nan"))
            pct = 100 * st if np.isfinite(st) else float("nan")
            side = c.get("side") or "-"
            print(
                f"  {side:5s}  {int(c['cycle']):5d}  {c['heel_strike_s']:13.3f}  "
                f"{c['toe_off_s']:9.3f}  {c['duration_s']:10.3f}  {pct:8.1f}"
            )
    _print_summary(summ, target_info)
    if args.plot:
        print(f"plot: {args.plot} ({plotted} cycles)")
    return 0


def _print_summary(summ: dict[str, Any], target_info: dict[str, Any]) -> None:
    """Per side the mean ± SD of the spatiotemporal parameters, symmetry, the target used."""
    shown = ("stride_time_s", "cadence_steps_per_min", "stance_fraction", "step_time_s",
             "double_support_fraction", "stride_length_m", "speed_m_s")
    for side, cols in summ["sides"].items():
        parts = []
        for col in shown:
            st = cols.get(col, {})
            if st.get("mean") is None:
                continue
            sd = f" ± {st['sd']:.3g}" if st.get("sd") is not None else ""
            parts.append(f"{col} {st['mean']:.3g}{sd}")
        if parts:
            print(f"{side} (mean ± SD of {cols['n_cycles']} cycles): " + ", ".join(parts))
    if summ["symmetry_index_pct"]:
        si = ", ".join(f"{k} {v:+.1f} %" for k, v in summ["symmetry_index_pct"].items())
        print(f"symmetry index (L − R) / mean: {si}")
    for side, t in target_info.items():
        where = "" if side == "None" else f"{side}: "
        note = f"; {t['note']}" if t.get("note") else ""
        print(f"target: {where}{t['feature']} against {t['name']} ({t['source']}){note}")
