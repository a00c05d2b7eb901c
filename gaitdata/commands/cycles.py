"""``gait cycles DATASET``: gait cycles per episode (heel strike / toe off, durations, errors)."""

from __future__ import annotations

import argparse
from typing import Any

HELP = "segment a dataset into gait cycles (events, FSM phases, a system's per-cycle metrics)"
DESCRIPTION = """\
Segment every episode of a dataset into gait cycles (heel strike to heel strike) and print, per
episode, each cycle's heel-strike and toe-off times in seconds from the episode start, its
duration and stance fraction (with --json: every column of the cycle table, i.e. also each FSM
phase's start and share of the cycle, by the phase names of the mapping's [fsm] codes, and the
action in force).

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

--plot draws the mean ± SD of a feature (--feature, default the knee angle) over the normalised
cycle (0-100 %), with Winter's normative knee curve (or --target CSV) overlaid.

examples:
  gait cycles data/knee
  gait cycles data/knee --contact observation.state.load_z --threshold 0.1 --json
  gait cycles data/knee --problem knee-fsm --json
  gait cycles data/knee --plot knee.png --feature observation.state.knee_angle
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
        metavar="CSV",
        default=None,
        help="normalised target cycle for the plot (default: Winter's knee curve)",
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


def _plot(ds: Any, cyc: Any, feature: str, path: str, target: str | None, n: int) -> int:
    """Mean ± SD of ``feature`` over the normalised cycles, written atomically; returns #cycles."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from gaitdata.errors import ConfigError
    from gaitdata.gait import cycle_curves
    from gaitdata.gait.targets import load_target_cycle

    arr = cycle_curves(ds, cyc, feature, n) if len(cyc) else np.zeros((0, n))
    if arr.shape[0] == 0:
        raise ConfigError(f"{ds.root}: no complete gait cycle to plot")
    pct = np.linspace(0.0, 100.0, n)
    mean, sd = np.nanmean(arr, axis=0), np.nanstd(arr, axis=0)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.fill_between(pct, mean - sd, mean + sd, alpha=0.3, label="± SD")
    ax.plot(pct, mean, label=f"mean of {arr.shape[0]} cycles")
    if target is not None or "knee" in feature.lower():
        tt, tv = load_target_cycle(target or "winter")
        ax.plot(100.0 * tt, tv, "k--", label="target" if target else "Winter (normative)")
    ax.set_xlabel("gait cycle (%)")
    unit = _unit_of(ds, feature)
    ax.set_ylabel(f"{feature} ({unit})" if unit else feature)
    ax.legend()
    fig.tight_layout()
    from gaitdata.util import atomic_write

    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100), suffix=".png")
    finally:
        plt.close(fig)
    return int(arr.shape[0])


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

    from gaitdata.commands._common import print_json
    from gaitdata.errors import ConfigError
    from gaitdata.gait import find_dim, segment
    from gaitdata.lerobot import Dataset

    ds = Dataset.open(args.dataset)
    _check_signal_options(ds, args)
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
    )
    plotted = None
    if args.plot:
        feature = args.feature or args.knee or find_dim(ds, "knee", "angle")
        if feature is None:
            raise ConfigError("--plot: no knee angle found; name the feature with --feature")
        plotted = _plot(ds, cyc, feature, args.plot, args.target, args.points)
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
                    {k: r[k] for k in (rows.columns if args.json else keys)}
                    for r in rows.to_dict("records")
                ],
            }
        )
    source = cyc.attrs.get("event_source", "")
    if cyc.attrs.get("event_notes"):
        from gaitdata.commands._common import warn

        for note in cyc.attrs["event_notes"]:
            warn("cycles", note)
    if args.json:
        print_json(
            {
                "dataset": str(ds.root),
                "fps": ds.fps,
                "event_source": source,
                "n_cycles": len(cyc),
                "episodes": episodes,
                "plot": args.plot,
            }
        )
        return 0
    print(
        f"{ds.root}: {len(cyc)} gait cycles in {ds.num_episodes} episodes "
        f"(events: {source}, {ds.fps} fps)"
    )
    if len(cyc) == 0:
        from gaitdata.commands._common import warn

        warn(
            "cycles",
            f"{ds.root}: no complete gait cycle found (events: {source or 'none'}); check the "
            "signal with `gait info`, or try --threshold / --sign, --events or another --contact",
        )
    for e in episodes:
        print(f"episode {e['episode']}: {e['n_cycles']} cycles")
        if e["cycles"]:
            print("  cycle  heel_strike_s  toe_off_s  duration_s  stance_%")
        for c in e["cycles"]:
            st = c.get("stance_fraction", float("nan"))
            pct = 100 * st if np.isfinite(st) else float("nan")
            print(
                f"  {int(c['cycle']):5d}  {c['heel_strike_s']:13.3f}  {c['toe_off_s']:9.3f}  "
                f"{c['duration_s']:10.3f}  {pct:8.1f}"
            )
    if args.plot:
        print(f"plot: {args.plot} ({plotted} cycles)")
    return 0
