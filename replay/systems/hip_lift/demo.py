"""``gait demo hip-lift``: the therapist-taught hip-lift robot, the whole loop in one command.

Stages (each prints a progress line with its wall time), everything under ``out_dir``::

    1 demonstrate  the simulated therapist lifts the harnessed patient (foot drop on the left)
                   in 5 sessions of 10 gait cycles, the robot under TDE impedance control with
                   K_d = 0 -> a ROS 2 MCAP bag (markers, robot pose and joints, force sensor)
    2 ingest       the bag -> a LeRobot v3.0 dataset with datasets/hip-lift-sim/mapping.toml
    3 xi           gait cycles (toe off to toe off) -> 5,000 samples each (cubic spline) ->
                   ξ = [Δx_p, ẋ_p,u, x_r] (.lfd)
    4 fit          GMR with 9 components (learners.GMR) -> policy/ (`gait fit gmr` does the same)
    5 imitate      the robot alone follows the GMR for the tracked patient state, 5 sessions of
                   the same patient (fresh seeds); the same patient unassisted and as the
                   paper's baseline (no cord, no robot) for comparison; gates: no scuffing,
                   rope force, robot speed, finite. Then the paper's rows: an inexperienced
                   therapist demonstrates (stages 1-4 again, under paper/), the robot imitates
                   with the paper's settings (K_d = 311.29 N/m, ẋ_d = 0)
    6 report       report.json (summary), report.md (Table I, gates, KS), fig4.png, fig5.png

``summary.max_clearance_mm`` holds the simulator's defaults (experienced therapist, K_d = 911.29
N/m, ẋ_d from the GMR); ``summary.paper_settings`` the same table under the paper's settings.
Also in report.md (not in the summary): the defaults' GMR imitated with the paper's K_d and
ẋ_d = 0 (the extra row).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitdata.errors import ConfigError
from gaitdata.options import int_problems, refuse, unknown_keys
from replay.demo_folder import prepare_demo_folder

__all__ = ["PAPER_SETTINGS", "HipLiftDemoResult", "hip_lift_demo", "recipe_path",
           "run_hip_lift_demo"]

_ENTRIES = ("recording", "dataset", "policy", "report", "paper")
PAPER_SETTINGS: dict[str, Any] = {"therapist_skill": "inexperienced",
                                  "stiffness_imitation": 311.29, "velocity_feedforward": False}
"""The paper's imitation settings (Sec. III: K_d = 311.29 N/m, desired velocity 0) and its
demonstrator (inexperienced users played the therapist)."""


@dataclass
class HipLiftDemoResult:
    """Exit ``status`` (0 every gate passed, 1 not), the report, files and stage timings."""

    status: int
    report: Any
    summary: dict[str, Any]
    paths: dict[str, Path] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)


def recipe_path() -> Path:
    """``datasets/hip-lift-sim/mapping.toml`` of this checkout."""
    repo = Path(__file__).resolve().parents[3] / "datasets" / "hip-lift-sim" / "mapping.toml"
    if not repo.is_file():
        raise ConfigError(
            "gait demo hip-lift: the recipe datasets/hip-lift-sim/mapping.toml is missing; run "
            "from a gaitdata checkout"
        )
    return repo


def run_hip_lift_demo(
    out_dir: str | Path = "demo-hip-lift",
    *,
    seed: int = 0,
    sessions: int = 5,
    episodes: int | None = None,
    cycles: int = 10,
    samples_per_cycle: int = 5000,
    n_components: int = 9,
    sim_options: dict[str, Any] | None = None,
    paper_settings: bool = True,
    log: Callable[[str], None] = print,
) -> HipLiftDemoResult:
    """Run the six stages (module docstring) into ``out_dir``.

    ``sim_options``: options of the ``hip-lift`` simulator (e.g. ``therapist_skill``); the
    therapist demonstrates ``sessions`` sessions; the validation runs ``episodes`` (default
    ``sessions``) imitation sessions of ``cycles`` gait cycles on patient 0 with seed
    ``seed + 1``; the report's demonstration scenario is the recorded demonstrations.
    """
    from replay.simulators import make

    n_val = sessions if episodes is None else episodes
    sim = make("hip-lift", dict(sim_options or {}))
    cfg = dataclasses.replace(sim.hl_config, cycles=cycles)  # type: ignore[attr-defined]
    out = Path(out_dir)
    prepare_demo_folder(out, _ENTRIES, "gait demo hip-lift")
    timings: dict[str, float] = {}
    paths: dict[str, Path] = {}

    def stage(i: int, name: str, t0: float, what: str) -> None:
        timings[name] = time.perf_counter() - t0
        log(f"[{i}/6] {name:<11} {what} ({timings[name]:.1f} s)")

    t0 = time.perf_counter()
    from replay.systems.hip_lift.record import record_sessions

    rec = record_sessions(out / "recording" / "demonstrations.mcap", sessions=sessions,
                          mode="demonstration", seed=seed, cycles=cycles, config=cfg)
    paths["recording"] = rec.path
    stage(1, "demonstrate", t0, f"{sessions} sessions x {cycles} cycles, therapist "
          f"{cfg.therapist_skill} -> {rec.path}")

    t0 = time.perf_counter()
    from gaitdata.pipeline import ingest

    ds = ingest([rec.path], mapping=recipe_path(), out=out / "dataset", progress=False)
    paths["dataset"] = out / "dataset"
    stage(2, "ingest", t0, f"{ds.num_episodes} episodes, {ds.num_frames} frames at {ds.fps} Hz")

    t0 = time.perf_counter()
    from learners.gmr import GMR
    from replay.systems.hip_lift.lfd import lfd_frames

    frames = lfd_frames(paths["dataset"], {"samples_per_cycle": samples_per_cycle})
    n_cyc = int(frames.X.shape[0]) // samples_per_cycle
    stage(3, "xi", t0, f"{n_cyc} cycles x {samples_per_cycle} samples -> xi "
          f"{frames.X.shape[0]} x 3")

    t0 = time.perf_counter()
    gmr = GMR(n_components=n_components, seed=seed).fit(frames)
    paths["policy"] = Path(gmr.save(out / "policy"))
    stage(4, "fit", t0, f"GMR {n_components} components, EM {gmr.n_iter_} iterations -> "
          f"{paths['policy']}")

    t0 = time.perf_counter()
    from replay.simulated import validate

    k_upd = min(sim.spec.converge_within, cycles - 1)  # one update = one cycle: K + H + 1 cycles
    rep = validate(paths["policy"], sim, episodes=n_val, seed=seed + 1, updates=k_upd,
                   hold_updates=cycles - 1 - k_upd, subjects=[0] * n_val)
    extras = rep.trajectories.extras
    extras["runs"]["demonstration"] = rec.run  # the recorded demonstrations (Table I's column)
    if paper_settings:
        from replay.systems.hip_lift.physics import HipLiftBatch
        from replay.systems.hip_lift.policy import policy_function

        paper = dataclasses.replace(cfg, stiffness_imitation=311.29, velocity_feedforward=False)
        b = HipLiftBatch(n_val, seed=seed + 1, config=paper, subjects=[0] * n_val)
        extras["extra_runs"] = {"imitation, paper's K_d = 311.29 N/m, ẋ_d = 0": b.run(
            "imitation", policy_function(gmr))}
        # the paper's rows: its demonstrator taught, its imitation settings
        pcfg = dataclasses.replace(cfg, **PAPER_SETTINGS)
        prec = record_sessions(out / "paper" / "recording" / "demonstrations.mcap",
                               sessions=sessions, mode="demonstration", seed=seed, cycles=cycles,
                               config=pcfg)
        pds = out / "paper" / "dataset"
        ingest([prec.path], mapping=recipe_path(), out=pds, progress=False)
        pgmr = GMR(n_components=n_components, seed=seed).fit(
            lfd_frames(pds, {"samples_per_cycle": samples_per_cycle}))
        paths["paper.policy"] = Path(pgmr.save(out / "paper" / "policy"))
        pb = HipLiftBatch(n_val, seed=seed + 1, config=pcfg, subjects=[0] * n_val)
        extras["paper_runs"] = {
            "unassisted": pb.run("unassisted"), "demonstration": prec.run,
            "imitation": pb.run("imitation", policy_function(pgmr)),
            "baseline": pb.run("baseline")}
        extras["paper_settings"] = dict(PAPER_SETTINGS)
    rep.dataset = {"role": "training data of the policy (the recorded demonstrations)",
                   "path": str(paths["dataset"])}
    rep.config["demo"] = {
        "training_seed": seed, "validation_seed": seed + 1, "sessions": sessions,
        "episodes": n_val,
        "cycles": cycles, "samples_per_cycle": samples_per_cycle,
        "demonstration_scenario": "the recorded demonstration sessions (the training data)",
    }
    stage(5, "imitate", t0, f"{n_val} sessions -> {'PASSED' if rep.passed else 'FAILED'}"
          + (" (+ the paper's rows)" if paper_settings else ""))

    t0 = time.perf_counter()
    from replay.report import write_report

    files = write_report(rep, out / "report")
    paths.update({f"report.{k}": v for k, v in files.items()})
    stage(6, "report", t0, str(out / "report"))
    log("")
    for line in rep.summary_lines():
        log(line)
    log("")
    for k, v in files.items():
        log(f"{k + ':':<10}{v}")
    log(f"total {sum(timings.values()):.1f} s")
    summary = rep.summary() or {}
    return HipLiftDemoResult(status=0 if rep.passed else 1, report=rep, summary=summary,
                             paths=paths, timings_s=timings)


_DEMO_OPTIONS = {"sessions": 2, "episodes": 1, "cycles": 3, "samples_per_cycle": 10,
                 "n_components": 1}


def hip_lift_demo(
    out: Path, *, seed: int, quick: bool, options: dict[str, Any], log: Callable[[str], None]
) -> int:
    """``gait demo hip-lift``: :func:`run_hip_lift_demo`; ``options`` (``--set``, and
    ``--episodes``): ``sessions``, ``episodes``, ``cycles``, ``samples_per_cycle``,
    ``n_components`` and any option of the ``hip-lift`` simulator (e.g.
    ``therapist_skill=inexperienced``); ``quick``: 3 sessions × 5 cycles, 1,000 samples per
    cycle."""
    from replay.systems.hip_lift.simulator import HipLiftSimulator

    own = {k: v for k, v in options.items() if k in _DEMO_OPTIONS}
    rest = {k: v for k, v in options.items() if k not in _DEMO_OPTIONS}
    who = "gait demo hip-lift"
    refuse(unknown_keys(who, rest, HipLiftSimulator.options,
                        hint=f" (and the demo's own: {', '.join(sorted(_DEMO_OPTIONS))})")
           + int_problems(who, own, _DEMO_OPTIONS))
    kw: dict[str, Any] = {k: int(v) for k, v in own.items()}
    if quick:
        kw.setdefault("sessions", 3)
        kw.setdefault("cycles", 5)
        kw.setdefault("samples_per_cycle", 1000)
    return run_hip_lift_demo(out, seed=seed, sim_options=rest, log=log, **kw).status
