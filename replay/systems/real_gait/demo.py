"""``gait demo real-gait``: learn from two gait labs' recordings, test open loop on unseen cycles.

BC of the ankle moment and GMR of the angles over gait phase, validated on cycles the learners did
not see (no simulator).

Stages, everything under ``out``::

    1 ingest     the Vicon C3D trial (../shared/data/gait/) -> a LeRobot dataset with
                 mapping.toml (angles, moments, events per side)
    2 cycles     lab A: that trial's cycles per side (the side's own heel strikes and features);
                 lab B: the 11 OpenSim cycles of the MATLAB file (mat-cycles.toml); each lab's
                 cycles written as a held-out dataset (one episode per cycle) in the real-gait
                 problem's layout
    3 loco       leave-one-cycle-out within each lab: BC of the ankle moment, GMR of the angles
                 over phase, the phase-mean reference
    4 cross-lab  train on one lab, test on the other (both ways)
    5 replay     BC trained on one lab -> policy/ -> `gait replay` open loop on the other lab's
                 held-out dataset with the real-gait gates (prediction_error,
                 ankle_moment_range, finite); the demo's exit status is theirs
    6 report     report.json, report.md, fig_bc.png, fig_gmr.png

Learners: papers/il-vs-rl-transtibial-prosthesis-mujoco.txt (BC of an expert's ankle torque) and
papers/therapist-taught-gmm-gmr-foot-drop.txt (GMR, mean and variance). Seeds: ``seed`` for every
fit and every bootstrap, fixed before the first run (default 0).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.options import int_problems, refuse, unknown_keys
from replay.demo_folder import prepare_demo_folder
from replay.systems.real_gait.evaluate import (
    ACTION_NAME,
    ANGLE_NAMES,
    BC_CONFIG,
    GMR_CONFIG,
    PHASE_BINS,
    STATE_NAMES,
    Held,
    coverage_summary,
    fit_bc,
    fit_gmr,
    held_out,
    mae_summary,
    normative_summary,
)
from replay.systems.real_gait.sources import (
    Cycle,
    c3d_cycles,
    data_dir,
    mat_cycles,
    recordings_dir,
    winter_bands,
)

__all__ = ["real_gait_demo", "run_real_gait_demo", "write_cycles"]

_ENTRIES = ("dataset", "policy", "report")
_OPTIONS = {"epochs": 1, "n_components": 1, "n_boot": 1, "folds": 1}


def write_cycles(out: Path, cycles: Sequence[Cycle], *, source: str) -> Path:
    """Cycles as a LeRobot dataset in the ``real-gait`` problem's layout: ``observation.state``
    (6: angles rad, velocities rad/s), ``action`` the measured ankle moment (N·m/kg),
    ``observation.gait_phase`` (0–1) and ``observation.fsm_phase`` (10 % phase bins, labelled);
    one episode per cycle (100 fps: the C3D's frame rate; lab B's cycles have 100 samples)."""
    from gaitdata.lerobot import DatasetWriter, Feature

    labels = [f"{100 * b // PHASE_BINS}-{100 * (b + 1) // PHASE_BINS} %" for b in range(PHASE_BINS)]
    units = ["rad"] * 3 + ["rad/s"] * 3
    features = {
        "observation.state": Feature("float64", (6,), list(STATE_NAMES), extra={"unit": units}),
        "action": Feature("float64", (1,), [ACTION_NAME], extra={"unit": ["N·m/kg"]}),
        "observation.gait_phase": Feature("float64", (1,), ["gait_phase"], extra={"unit": ["1"]}),
        "observation.fsm_phase": Feature("int64", (1,), ["phase_bin"],
                                         extra={"unit": ["1"], "labels": labels}),
    }
    with DatasetWriter(out, fps=100, features=features, robot_type="human_leg",
                       gaitdata_meta={"problem": "real-gait", "source": source}) as w:
        for c in cycles:
            w.add_episode({
                "observation.state": c.state, "action": c.ankle_moment_nm_per_kg[:, None],
                "observation.gait_phase": c.phase[:, None],
                "observation.fsm_phase": np.minimum((c.phase * PHASE_BINS).astype(np.int64),
                                                    PHASE_BINS - 1)[:, None],
            }, task="walking", metadata={"lab": c.lab, "side": c.side, "cycle": c.index,
                                         "start_s": c.start_s, "source": source})
    return out


def _loco(cycles: Sequence[Cycle], folds: int | None) -> tuple[list[list[Cycle]],
                                                                list[list[Cycle]]]:
    held = list(range(len(cycles))) if folds is None else list(range(min(folds, len(cycles))))
    return ([[c for j, c in enumerate(cycles) if j != i] for i in held],
            [[cycles[i]] for i in held])


def _side(h: Held, side: str) -> Held:
    keep = [i for i, c in enumerate(h.cycles) if c.side == side]
    return Held(*([getattr(h, f)[i] for i in keep]
                  for f in ("cycles", "bc", "ref", "gmr_mean", "gmr_sd")))


def _evaluation(h: Held, *, seed: int, n_boot: int) -> dict[str, Any]:
    """MAE and ±2σ coverage on the held-out cycles; with both sides held out, also per side."""
    doc: dict[str, Any] = {"mae": mae_summary(h, seed=seed, n_boot=n_boot),
                           "gmr_coverage_2sd": coverage_summary(h, seed=seed, n_boot=n_boot),
                           "held_out_cycles": [c.name for c in h.cycles]}
    sides = sorted({c.side for c in h.cycles})
    if len(sides) > 1:
        doc["by_side"] = {}
        for side in sides:
            sub = _side(h, side)
            doc["by_side"][side] = {"mae": mae_summary(sub, seed=seed, n_boot=n_boot),
                                    "gmr_coverage_2sd": coverage_summary(sub, seed=seed,
                                                                         n_boot=n_boot)}
    return doc


def run_real_gait_demo(out_dir: str | Path = "demo-real-gait", *, seed: int = 0,
                       epochs: int | None = None, n_components: int | None = None,
                       n_boot: int = 2000, folds: int | None = None,
                       log: Callable[[str], None] = print) -> tuple[int, dict[str, Any]]:
    """The six stages (module docstring) into ``out_dir``; returns (exit status, report doc).
    ``folds``: hold out only the first ``folds`` cycles of each lab (default: every cycle)."""
    from gaitdata.pipeline import ingest
    from replay.logged import open_loop

    out = Path(out_dir)
    prepare_demo_folder(out, _ENTRIES, "gait demo real-gait")
    src, rec = data_dir(), recordings_dir()
    timings: dict[str, float] = {}

    def stage(i: int, name: str, t0: float, what: str) -> None:
        timings[name] = time.perf_counter() - t0
        log(f"[{i}/6] {name:<10} {what} ({timings[name]:.1f} s)")

    t0 = time.perf_counter()
    c3d = rec / "gaitalytics_treadmill_events.c3d"
    ds = ingest([c3d], mapping=src / "mapping.toml", out=out / "dataset" / "c3d",
                progress=False)
    stage(1, "ingest", t0, f"{c3d.name}: {ds.num_episodes} episode, {ds.num_frames} frames")

    t0 = time.perf_counter()
    lab_a = c3d_cycles(ds, "lab A")
    lab_b = mat_cycles(rec / "falisse3dpredictsim_ExperimentalData.mat", src / "mat-cycles.toml",
                       "lab B")
    held_paths = {"lab A": write_cycles(out / "dataset" / "lab-a-cycles", lab_a, source=c3d.name),
                  "lab B": write_cycles(out / "dataset" / "lab-b-cycles", lab_b,
                                        source="falisse3dpredictsim_ExperimentalData.mat")}
    n_side = {s: sum(c.side == s for c in lab_a) for s in ("left", "right")}
    stage(2, "cycles", t0, f"lab A {n_side['left']} left + {n_side['right']} right, "
          f"lab B {len(lab_b)} right")

    kw: dict[str, Any] = {"seed": seed, "epochs": epochs, "n_components": n_components}
    t0 = time.perf_counter()
    loco = {}
    for lab, cyc in (("lab A", lab_a), ("lab B", lab_b)):
        tr, te = _loco(cyc, folds)
        loco[lab] = held_out(tr, te, **kw)
    stage(3, "loco", t0, f"{sum(len(h.cycles) for h in loco.values())} folds")

    t0 = time.perf_counter()
    cross = {"lab A -> lab B": held_out([lab_a], [lab_b], **kw),
             "lab B -> lab A": held_out([lab_b], [lab_a], **kw)}
    stage(4, "cross-lab", t0, "both ways")

    t0 = time.perf_counter()
    replays: dict[str, Any] = {}
    policies: dict[str, Any] = {}
    for train_lab, train, test_lab in (("lab A", lab_a, "lab B"), ("lab B", lab_b, "lab A")):
        tag = train_lab.replace(" ", "-").lower()
        bc = fit_bc(train, seed=seed, epochs=epochs)
        p = Path(bc.save(out / "policy" / f"bc-{tag}"))
        policies[train_lab] = fit_gmr(train, seed=seed, n_components=n_components)
        policies[train_lab].save(out / "policy" / f"gmr-{tag}")
        rep = open_loop(p, held_paths[test_lab], mode="frame")
        replays[f"{train_lab} -> {test_lab}"] = rep
    status = 0 if all(r.passed for r in replays.values()) else 1
    stage(5, "replay", t0, ", ".join(f"{k}: {'PASSED' if r.passed else 'FAILED'}"
                                     for k, r in replays.items()))

    t0 = time.perf_counter()
    w = winter_bands(rec / "winter_normative_EpicToolbox_Biomechanics_Data.xlsx")
    doc: dict[str, Any] = {
        "kind": "real_gait",
        "passed": status == 0,
        "seed": seed,
        "config": {"bc": {**BC_CONFIG, **({"epochs": epochs} if epochs else {})},
                   "gmr": {**GMR_CONFIG, **({"n_components": n_components}
                                            if n_components else {})},
                   "n_boot": n_boot, "folds": folds, "phase_bins": PHASE_BINS,
                   "interval": "95 % percentile bootstrap over held-out cycles"},
        "units": {ACTION_NAME: "N·m/kg", **{n: "rad" for n in ANGLE_NAMES}},
        "sources": {"lab A": {"file": c3d.name, "cycles": len(lab_a), **n_side},
                    "lab B": {"file": "falisse3dpredictsim_ExperimentalData.mat",
                              "cycles": len(lab_b)}},
        "leave_one_cycle_out": {lab: _evaluation(h, seed=seed, n_boot=n_boot)
                                for lab, h in loco.items()},
        "cross_lab": {k: _evaluation(h, seed=seed, n_boot=n_boot) for k, h in cross.items()},
        "normative": {lab: normative_summary(cyc, w, seed=seed, n_boot=n_boot,
                                             gmr=policies[lab])
                      for lab, cyc in (("lab A", lab_a), ("lab B", lab_b))},
        "replay": {k: r.to_dict(max_violations=5) for k, r in replays.items()},
        "timings_s": timings,
    }
    from replay.systems.real_gait.report import write_figures, write_markdown

    rdir = out / "report"
    rdir.mkdir(parents=True, exist_ok=True)
    figs = write_figures(rdir, loco, cross, w)
    doc["figures"] = {k: str(v) for k, v in figs.items()}
    from gaitdata.util import atomic_write, to_jsonable

    text = json.dumps(to_jsonable(doc), indent=2, allow_nan=False) + "\n"
    md = "\n".join(write_markdown(doc)) + "\n"
    atomic_write(rdir / "report.json", lambda p: p.write_text(text, encoding="utf-8"))
    atomic_write(rdir / "report.md", lambda p: p.write_text(md, encoding="utf-8"))
    stage(6, "report", t0, str(rdir))
    for line in write_markdown(doc, short=True):
        log(line)
    log(f"total {sum(timings.values()):.1f} s")
    return status, doc


def real_gait_demo(out: Path, *, seed: int, quick: bool, options: dict[str, Any],
                   log: Callable[[str], None]) -> int:
    """``gait demo real-gait``: :func:`run_real_gait_demo`; ``options`` (``--set``): ``epochs``
    (BC), ``n_components`` (GMR), ``n_boot``, ``folds``; ``quick``: 2 folds per lab, 10 BC
    epochs, 5 GMR components, 200 bootstrap draws."""
    who = "gait demo real-gait"
    refuse(unknown_keys(who, options, _OPTIONS) + int_problems(who, options, _OPTIONS))
    kw: dict[str, Any] = {k: int(v) for k, v in options.items()}
    if quick:
        kw.setdefault("folds", 2)
        kw.setdefault("epochs", 10)
        kw.setdefault("n_components", 5)
        kw.setdefault("n_boot", 200)
    return run_real_gait_demo(out, seed=seed, log=log, **kw)[0]
