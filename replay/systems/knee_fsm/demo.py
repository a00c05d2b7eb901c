"""``gait demo``: the whole loop on an embedded default, for a new user's first five minutes.

Stages (each prints a progress line with its wall time), everything under ``out_dir``::

    1 simulate  four exploratory sessions of the knee-prosthesis simulator, one simulated person
                each (subjects 0-3) -> a ROS 2 MCAP bag
                (replay.systems.knee_fsm.record.record_sessions; the behaviour
                policy of the paper's data collection, which used two sessions of one person)
    2 ingest    the bag -> a LeRobot v3.0 dataset with the knee-fsm-sim recipe (mapping.toml)
    3 segment   gait cycles (heel strikes from the load cell, FSM phases from the logged state)
    4 tuples    per-phase (x, u, x') tuples, 7-cycle windows under one impedance (paper Sec. III-C)
    5 fit       quadratic policy iteration per phase (learners.PhasedPolicy over
                QuadraticPolicyIteration) with Q̂ from an identified increment model and the
                duration weighted as the peak (MODEL_POLICY: gamma 0.8, Rx = diag(10, 10),
                Ru = I, Table I bounds); ``policy="paper"`` is the paper's own configuration
                (PAPER_POLICY: eq. (15) Bellman-residual evaluation, Rx = diag(10, 1), 100
                iterations from the zero policy), ``policy="lstdq"`` the same with LSTD-Q
                (LSTDQ_POLICY), ``policy="duration"`` DURATION_POLICY; with the safe-range
                projection (PhasedPolicy safe_range = the simulator's SAFE_RANGE: each update
                is eq. (17) over the room left to the limits)
    6 validate  closed loop in the simulator, the paper's protocol (Sec. IV): three sessions of
                10 updates to reach the band and 30 more to stay in it (40 updates), on the
                training subject 0, from three initial impedance sets with starting errors like
                the paper's: of 30 sets drawn from the whole safe range with a seed stream the
                training never used, the three whose initial |peak error| per phase is closest to
                the paper's means (4.2°, 4.3°, 4.9°, 3.2°)
                (the paper's before/after measure too: 20-cycle acclimation walks at each
                episode's initial and final impedance, :mod:`.acclimation`)
    7 report    report.json + report.md + errors.png / impedance.png / knee.png

Folder layout: ``recording/`` (the bag), ``dataset/``, ``tuples.parquet``, ``policy/``,
``report/``. A marker file ``.gait-demo`` identifies a demo folder: rerunning the demo into it
replaces those entries, and the demo refuses to overwrite them in a folder without the marker.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.errors import ConfigError
from gaitdata.options import int_problems, refuse, unknown_keys
from replay.demo_folder import prepare_demo_folder
from replay.systems.knee_fsm.acclimation import ACCLIMATION_CYCLES
from replay.systems.knee_fsm.problem import RECIPE_TUPLES

__all__ = [
    "DEMO_TUPLES",
    "DURATION_POLICY",
    "LSTDQ_POLICY",
    "MODEL_POLICY",
    "PAPER_FINAL_PEAK_ERROR_DEG",
    "PAPER_INITIAL_PEAK_ERROR_DEG",
    "PAPER_POLICY",
    "DemoResult",
    "knee_demo",
    "paper_like_initial",
    "recipe_path",
    "run_demo",
]

_ENTRIES = ("recording", "dataset", "tuples.parquet", "policy", "report")

KNEE = "knee-fsm"
"""The problem (and simulator) this demo runs."""

DEMO_TUPLES: dict[str, Any] = dict(RECIPE_TUPLES)
"""Tuple extraction for the recipe's features: :data:`.problem.RECIPE_TUPLES`."""


@dataclass
class DemoResult:
    """What :func:`run_demo` produced: exit ``status`` (0 passed, 1 a gate failed), the
    :class:`~replay.validate.ValidationReport`, the files written and each stage's wall time."""

    status: int
    report: Any
    paths: dict[str, Path] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)


PAPER_POLICY: dict[str, Any] = {
    "gamma": 0.8,
    "evaluation": "residual",
    "Rx": [10.0, 1.0],
    "max_iter": 100,
    "tol": 0.0,
    "phase_params": None,
}
"""The paper's configuration (Sec. III-B, IV-B): each policy evaluated by the Bellman-residual
convex programme of eq. (15) with S ⪰ 0 (``QuadraticPolicyIteration(evaluation="residual")``),
γ = 0.8, Rx = diag(10, 1), Ru = I, 100 iterations of Algorithm 1 (``tol`` 0: all of them, as the
paper's Fig. 2), zero initial policy, Table I bounds. ``run_demo(policy="paper")``."""

LSTDQ_POLICY: dict[str, Any] = {
    "gamma": 0.8,
    "evaluation": "lstd",
    "Rx": [10.0, 1.0],
    "phase_params": None,
}
"""A named variant: the paper's cost and γ with each policy evaluated by LSTD-Q (the least-squares
fixed point, consistent under transition noise where eq. (15) is biased; DESIGN.md, Learner notes)
instead of eq. (15): γ = 0.8, Rx = diag(10, 1), Ru = I, Table I bounds, the learner's default
iterations and tolerance. ``run_demo(policy="lstdq")``; what ``policy="paper"`` ran before
eq. (15) was wired in."""

DURATION_POLICY: dict[str, Any] = {"gamma": 0.95, "phase_params": {"SWF": {"Ru": [0.1, 0.1, 1.0]}}}
"""A configuration that corrects swing durations: the paper's Rx and Table I bounds, with
γ = 0.95 and, in swing flexion, Ru = diag(0.1, 0.1, 1) (stiffness and damping steps a tenth as
costly). ``run_demo(policy="duration")``; not the default (see below and MODEL_POLICY).

Why (datasets/knee-fsm-sim/SWEEP.md, measured): the swing durations move by only 0.1–0.3 % of
the cycle per Table I step of stiffness or damping, so with γ = 0.8 (a horizon of ~5 updates) and
a unit cost per full step, correcting a duration error does not pay back its action cost — the
closed-loop duration mode of the learned policy has eigenvalue ≈ 1 (SWF 0.998, SWE 1.01–1.02:
not corrected), and people whose natural swing timing is off by 1.5–2.5 % stay outside ±2 %.
With the longer horizon and the cheaper swing-flexion stiffness/damping steps the SWF duration
mode contracts (eigenvalue ≈ 0.92) and the SWE one no longer drifts — when the duration terms of
Q̂ are well determined: it passes more unseen people than the LSTD-Q configuration
(LSTDQ_POLICY) on every realisation of simulator tuples measured, but fitted on the demo's own
4 recorded sessions it does not (21/30, 12/30 vs 22/30, 11/30 at seed 4242); with 3 sessions
per person it does (SWEEP.md §9–10), at about three times the demo's simulate time. Superseded
as the demo's default by MODEL_POLICY (SWEEP.md §12)."""

MODEL_POLICY: dict[str, Any] = {
    "gamma": 0.8,
    "evaluation": "model",
    "model": "increment",
    "Rx": [10.0, 10.0],
    "phase_params": None,
}
"""Q̂ from an identified model, with the duration weighted as the peak: per phase
``x' = x + B u`` fitted by least squares and Hewer's policy iteration on it
(``QuadraticPolicyIteration(evaluation="model", model="increment")``, beyond the paper), Rx =
diag(10, 10) on the normalised [peak, duration] errors, γ = 0.8 and Ru = I as the paper, Table I
bounds. The demo's default (``run_demo(policy="model")``).

Why (datasets/knee-fsm-sim/SWEEP.md §12, measured): the swing durations' responses to a Table I
step (0.08–0.64 % of the cycle) are small against the per-update noise, so the duration terms of an
LSTD-Q kernel are poorly determined and acting on them with a larger duration weight made things
worse (§2); in the model's B every duration lever the policy needs is resolved at 4.6–8.9
standard errors from the same tuples (the demo's 280 per phase), and with
it the duration weight corrects the durations instead of trading peak error for them. Through the
demo's own 4 recorded sessions it passes 27–30/30 on the training subject and 24–28/30 on unseen
people at six sweep seeds (the LSTD-Q configuration, LSTDQ_POLICY, then called "paper": 21–25
and 11–19).

Limitation (measured): Rx weighs the *normalised* errors (the tuples' max |x|, the paper's
convention), so the weight of a duration percent depends on how far the durations spread in the
data. With 2 sessions × 12 updates (24 tuples per phase) the SWF duration scale is 1.07 % (2.31 %
with the default 4 × 70) and the design trades the SWF peak for the duration (−6.4° on one
episode); with 4 × 12 (``--quick``, 48 tuples) it passes."""

POLICIES: dict[str, dict[str, Any]] = {
    "paper": PAPER_POLICY,
    "lstdq": LSTDQ_POLICY,
    "duration": DURATION_POLICY,
    "model": MODEL_POLICY,
}
"""The knee demo's policy configurations by name (``run_demo(policy=…)``); ``"default"`` is an
alias of the default, ``"model"`` (:data:`POLICY_ALIASES`)."""

POLICY_ALIASES: dict[str, str] = {"default": "model"}
"""Other names ``run_demo(policy=…)`` accepts, and the configuration each means."""

TRAINING_SUBJECT = 0
"""The simulated person who walks the validation episodes (one of the training sessions' people)."""

PAPER_INITIAL_PEAK_ERROR_DEG: dict[str, tuple[float, float]] = {
    "STF": (4.18, 3.28),
    "STE": (4.33, 0.44),
    "SWF": (4.92, 3.78),
    "SWE": (3.21, 1.23),
}
"""The paper's mean ± SD absolute initial peak error per phase over its three sessions (Sec. IV-C);
the largest single one was 7.4° (SWF, Fig. 4)."""

PAPER_FINAL_PEAK_ERROR_DEG: dict[str, tuple[float, float]] = {
    "STF": (0.56, 0.47),
    "STE": (1.11, 0.66),
    "SWF": (0.14, 0.04),
    "SWE": (0.25, 0.23),
}
"""The paper's mean ± SD absolute final peak error per phase (Sec. IV-C)."""

CANDIDATES = 30
"""Initial sets drawn (whole safe range) to choose the paper-like three from."""


def paper_like_initial(
    n: int, seed: int, subject: int = TRAINING_SUBJECT, candidates: int = CANDIDATES
) -> tuple[Any, Any]:
    """``n`` initial impedance sets (n, 12) SI with starting errors like the paper's.

    ``candidates`` sets are drawn uniformly from the whole safe range (``KNEE_FSM.initial_settings``
    with spread 1.0, ``numpy.random.default_rng(SeedSequence(seed).spawn(2)[1])`` as
    :func:`replay.validate` draws them); each is walked for one update (4 cycles) by ``subject``;
    the ``n`` whose per-phase |peak error| (°) is nearest (Euclidean) to the paper's means are
    returned, in draw order, with their measured initial |peak errors| (n, 4) in °.
    """
    from replay.simulated import seed_children
    from replay.systems.knee_fsm.physics import KneeFSMBatch
    from replay.systems.knee_fsm.problem import KNEE_FSM

    sim_seed, init_seed = seed_children(int(seed))
    cand = KNEE_FSM.initial_settings(candidates, np.random.default_rng(init_seed), 1.0)
    sim = KneeFSMBatch(candidates, seed=sim_seed, subjects=[int(subject)] * candidates)
    err = sim.run(cand, sim.config.cycles_per_update).errors.mean(axis=1)
    peaks = np.degrees(np.abs(err[:, 0::2]))
    target = np.array([PAPER_INITIAL_PEAK_ERROR_DEG[p][0] for p in PAPER_INITIAL_PEAK_ERROR_DEG])
    dist = np.where(np.isfinite(peaks).all(axis=1), np.linalg.norm(peaks - target, axis=1), np.inf)
    pick = np.sort(np.argsort(dist, kind="stable")[:n])
    return cand[pick], peaks[pick]


def recipe_path() -> Path:
    """The knee-fsm-sim mapping: the repository's ``datasets/knee-fsm-sim/mapping.toml`` when
    running from a clone, else the copy shipped inside the package (``gaitdata/data``)."""
    repo = Path(__file__).resolve().parents[3] / "datasets" / "knee-fsm-sim" / "mapping.toml"
    if repo.is_file():
        return repo
    from importlib import resources

    shipped = resources.files("gaitdata").joinpath("data/knee-fsm-sim.toml")
    if not shipped.is_file():
        raise ConfigError(
            "gait demo: the knee-fsm-sim recipe is missing (datasets/knee-fsm-sim/mapping.toml and "
            "gaitdata/data/knee-fsm-sim.toml); reinstall gaitdata"
        )
    return Path(str(shipped))


def run_demo(
    out_dir: str | Path = "demo-output",
    *,
    seed: int = 0,
    sessions: int = 4,
    session_updates: int = 70,
    cycles_per_update: int = 7,
    episodes: int = 3,
    updates: int = 10,
    hold_updates: int = 30,
    training_subjects: list[int] | None = None,
    project: bool = True,
    policy: str = "model",
    log: Callable[[str], None] = print,
) -> DemoResult:
    """Run the seven stages (module docstring) into ``out_dir``; returns a :class:`DemoResult`.

    ``sessions`` × ``session_updates`` exploratory updates of ``cycles_per_update`` cycles are
    recorded with ``seed``, session s walked by ``training_subjects[s]`` (default ``0, 1, …``);
    validation runs ``episodes`` episodes on subject 0 with seed ``seed + 1`` (its own
    SeedSequence streams) for ``updates`` + ``hold_updates`` updates, from the paper-like initial
    sets of :func:`paper_like_initial`. ``project``: fit the policy with the safe-range
    projection (``False``: the plain policy, as the paper; for comparisons). ``policy``:
    ``"model"`` (default; ``"default"`` is the same) fits with :data:`MODEL_POLICY`, ``"paper"``
    with :data:`PAPER_POLICY` (the paper's configuration: eq. (15) evaluation, γ = 0.8,
    Rx = diag(10, 1), Ru = I, 100 iterations, zero initial policy), ``"lstdq"`` with
    :data:`LSTDQ_POLICY` (the same with LSTD-Q evaluation), ``"duration"`` with
    :data:`DURATION_POLICY`. The report adds the paper's before/after measure: the initial and
    final errors as 20-cycle acclimation averages (:mod:`.acclimation`), beside the errors of
    the first and last 4-cycle update (``peak_error_vs_paper``).
    """
    if policy not in POLICIES and policy not in POLICY_ALIASES:
        raise ConfigError(
            f"gait demo: policy {policy!r}: expected one of {', '.join(_policy_names())}"
        )
    policy = POLICY_ALIASES.get(policy, policy)
    subjects = list(range(sessions)) if training_subjects is None else list(training_subjects)
    out = Path(out_dir)
    prepare_demo_folder(out, _ENTRIES, "gait demo")
    timings: dict[str, float] = {}
    paths: dict[str, Path] = {}
    total = 7

    def stage(i: int, name: str, t0: float, what: str) -> None:
        timings[name] = time.perf_counter() - t0
        log(f"[{i}/{total}] {name:<9} {what} ({timings[name]:.1f} s)")

    # 1 simulate
    t0 = time.perf_counter()
    from replay.systems.knee_fsm.record import record_sessions

    bag = out / "recording"
    written = record_sessions(
        bag,
        sessions=sessions,
        fmt="mcap",
        seed=seed,
        updates=session_updates,
        cycles_per_update=cycles_per_update,
        subjects=subjects,
    )
    bag = Path(written.path)
    paths["recording"] = bag
    stage(
        1,
        "simulate",
        t0,
        f"{sessions} sessions (subjects {', '.join(map(str, subjects))}) x {session_updates} "
        f"updates x {cycles_per_update} cycles -> ROS 2 MCAP {bag}",
    )

    # 2 ingest
    t0 = time.perf_counter()
    from gaitdata.pipeline import ingest

    recipe = recipe_path()
    sources = _bag_sources(bag)
    ds = ingest(sources, mapping=recipe, out=out / "dataset", progress=False)
    paths["dataset"] = out / "dataset"
    stage(
        2,
        "ingest",
        t0,
        f"{ds.num_episodes} episodes, {ds.num_frames} frames at {ds.fps} Hz with {recipe}",
    )

    # 3 segment
    t0 = time.perf_counter()
    from gaitdata.gait import segment

    cyc = segment(
        ds,
        contact=DEMO_TUPLES["contact"],
        threshold=DEMO_TUPLES["threshold"],
        knee=DEMO_TUPLES["knee"],
        fsm=DEMO_TUPLES["fsm"],
        action=DEMO_TUPLES["action"],
        problem=KNEE,
    )
    stage(3, "segment", t0, f"{len(cyc)} gait cycles")

    # 4 tuples
    t0 = time.perf_counter()
    from gaitdata.tuples import extract

    # the table of stage 3, same options
    tup = extract(ds, dict(DEMO_TUPLES), cycles=cyc, problem=KNEE)
    paths["tuples"] = tup.save(out / "tuples.parquet")
    per_phase = ", ".join(f"{p} {int((tup.phase == p).sum())}" for p in tup.phases)
    stage(4, "tuples", t0, f"{len(tup)} tuples ({per_phase}) -> {paths['tuples']}")

    # 5 fit
    t0 = time.perf_counter()
    from learners import PhasedPolicy, QuadraticPolicyIteration
    from replay.systems.knee_fsm.problem import PHASES, SAFE_RANGE

    safe = {p: SAFE_RANGE[3 * i : 3 * i + 3] for i, p in enumerate(PHASES)} if project else None
    design = POLICIES[policy]
    base = QuadraticPolicyIteration(**{k: v for k, v in design.items() if k != "phase_params"})
    rx = np.asarray(base.Rx).tolist()  # the learner's own parameters, defaults included
    pol = PhasedPolicy(
        base=base,
        safe_range=safe,
        phase_params=design["phase_params"],
    ).fit(tup)
    paths["policy"] = Path(pol.save(out / "policy", plots=True))
    iters = {
        p: q.n_iter_ for p, q in pol.policies_.items() if isinstance(q, QuadraticPolicyIteration)
    }
    stage(
        5,
        "fit",
        t0,
        "quadratic policy iteration per phase (iterations: "
        + ", ".join(f"{p} {n}" for p, n in iters.items())
        + (f"; identified model ({base.model})" if base.evaluation == "model" else "")
        + ("; eq. (15) Bellman-residual evaluation" if base.evaluation == "residual" else "")
        + ("; LSTD-Q evaluation" if base.evaluation == "lstd" else "")
        + f"; gamma {base.gamma:g}; Rx diag({', '.join(map(str, rx))})"
        + ("; SWF Ru diag(0.1, 0.1, 1)" if design["phase_params"] else "; Ru = I")
        + f"; safe-range projection {'on' if project else 'off'}) -> {paths['policy']}",
    )

    # 6 validate
    t0 = time.perf_counter()
    from replay.report import write_report
    from replay.simulated import validate

    initial, initial_peaks = paper_like_initial(episodes, seed + 1)
    rep = validate(
        paths["policy"],
        "knee-fsm",
        initial=initial,
        updates=updates,
        hold_updates=hold_updates,
        seed=seed + 1,
        subjects=[TRAINING_SUBJECT] * episodes,
    )
    measured = np.degrees(np.abs(rep.trajectories.state[:, 0, 0::2]))
    final = np.degrees(np.abs(rep.trajectories.state[:, -1, 0::2]))
    comparison = {
        p: {
            "initial_deg": [float(np.mean(measured[:, i])), float(np.std(measured[:, i]))],
            "paper_initial_deg": list(PAPER_INITIAL_PEAK_ERROR_DEG[p]),
            "final_deg": [float(np.mean(final[:, i])), float(np.std(final[:, i]))],
            "paper_final_deg": list(PAPER_FINAL_PEAK_ERROR_DEG[p]),
        }
        for i, p in enumerate(PHASES)
    }
    acclimation = _acclimation_comparison(rep, seed + 1)
    unseen = _min_distance_to_logged(rep.trajectories.settings[:, 0], ds)
    rep.dataset = {
        "role": "training data of the policy",
        "path": str(paths["dataset"]),
        "sha256": tup.provenance["dataset_sha256"],  # hashed once, by extract
        "tuples": str(paths["tuples"]),
    }
    rep.config["demo"] = {
        "training_seed": seed,
        "validation_seed": seed + 1,
        "subject": TRAINING_SUBJECT,
        "training_subjects": subjects,
        "sessions": sessions,
        "session_updates": session_updates,
        "cycles_per_update": cycles_per_update,
        "initial_sets_min_distance_to_training": unseen,
        "initial_sets": f"the {episodes} of {CANDIDATES} sets drawn from the whole safe range "
        "(spread 1.0) whose initial |peak error| per phase is nearest the paper's means",
        "initial_screen_peak_error_deg": initial_peaks.tolist(),
        "peak_error_vs_paper": comparison,
        "acclimation_peak_error_vs_paper": acclimation,
        "policy": {
            "learner": "PhasedPolicy(QuadraticPolicyIteration)",
            "gamma": base.gamma,
            "Rx": rx,
            "evaluation": base.evaluation,
            "Ru": "identity" if not design["phase_params"] else "identity, phase_params aside",
            "phase_params": design["phase_params"],
            "design": policy,
            "max_iter": base.max_iter,
            "tol": base.tol,
            "safe_range_projection": project,
        },
        "note": "initial impedance sets come from SeedSequence(seed + 1), a stream the training "
        "sessions never used; distance = min over logged impedances of the max |difference| "
        "relative to the safe range width",
    }
    stage(
        6,
        "validate",
        t0,
        f"{episodes} episodes x {updates + hold_updates} updates "
        f"-> {'PASSED' if rep.passed else 'FAILED'}",
    )

    # 7 report
    t0 = time.perf_counter()
    files = write_report(rep, out / "report")
    paths.update({f"report.{k}": v for k, v in files.items()})
    stage(7, "report", t0, f"{out / 'report'}")

    log("")
    for line in rep.summary_lines():
        log(line)
    log("initial -> final |peak error| per phase, mean ± SD over the episodes, vs the paper's:")
    for p, c in comparison.items():
        a, b = c["initial_deg"], c["final_deg"]
        pa, pb = c["paper_initial_deg"], c["paper_final_deg"]
        log(
            f"  {p}: {a[0]:.1f} ± {a[1]:.1f}° -> {b[0]:.2f} ± {b[1]:.2f}°   "
            f"(paper {pa[0]:.1f} ± {pa[1]:.1f}° -> {pb[0]:.2f} ± {pb[1]:.2f}°)"
        )
    log(
        f"the same as the paper measures it, {ACCLIMATION_CYCLES}-cycle acclimation averages at "
        "the initial and final impedance:"
    )
    for p, c in acclimation["phases"].items():
        a, b = c["initial_deg"], c["final_deg"]
        log(f"  {p}: {a[0]:.1f} ± {a[1]:.1f}° -> {b[0]:.2f} ± {b[1]:.2f}°")
    log("")
    log(f"report:    {files['markdown']}")
    log(f"json:      {files['json']}")
    for k in ("errors", "impedance", "knee"):
        log(f"plot:      {files[k]}")
    log(f"total {sum(timings.values()):.1f} s")
    return DemoResult(status=0 if rep.passed else 1, report=rep, paths=paths, timings_s=timings)


def _bag_sources(bag: Path) -> list[Path]:
    """The files/folders to ingest: one bag folder or file, or every bag inside a folder."""
    if bag.is_file() or (bag / "metadata.yaml").is_file():
        return [bag]
    if bag.is_dir():
        found = sorted(
            p
            for p in bag.iterdir()
            if p.suffix in (".mcap", ".db3", ".bag") or (p / "metadata.yaml").is_file()
        )
        if found:
            return found
    raise ConfigError(f"gait demo: the simulator wrote no bag at {bag}")


def _min_distance_to_logged(initial: Any, ds: Any) -> float | None:
    """Smallest distance from an initial set to any impedance logged in the training data:
    the max |difference| over the 12 parameters relative to the safe range's width."""
    from replay.systems.knee_fsm.problem import SAFE_RANGE

    logged = np.unique(np.asarray(ds.to_numpy(DEMO_TUPLES["action"]), dtype=np.float64), axis=0)
    width = SAFE_RANGE[:, 1] - SAFE_RANGE[:, 0]
    d = np.abs(np.asarray(initial)[:, None, :] - logged[None, :, :]) / width
    return float(d.max(axis=2).min()) if d.size else None


def knee_demo(
    out: Path, *, seed: int, quick: bool, options: dict[str, Any], log: Callable[[str], None]
) -> int:
    """``gait demo`` / ``gait demo knee-fsm``: :func:`run_demo` with ``options`` (``episodes``,
    ``sessions`` — session s walked by simulated person s mod 4 —, ``session_updates``,
    ``updates``, ``hold_updates``, ``policy`` = ``"model"`` (= ``"default"``) | ``"paper"`` |
    ``"lstdq"`` | ``"duration"``);
    ``quick`` records
    shorter sessions."""
    allowed = {"episodes", "sessions", "session_updates", "updates", "hold_updates", "policy"}
    refuse(unknown_keys("gait demo knee-fsm", options, allowed))
    problems = []
    pol = options.get("policy", "model")
    if pol not in POLICIES and pol not in POLICY_ALIASES:
        problems.append(
            f"gait demo knee-fsm: policy must be one of {', '.join(_policy_names())}, got {pol!r}"
        )
    ints = {"episodes": 1, "sessions": 1, "session_updates": 2, "updates": 1, "hold_updates": 0}
    refuse(problems + int_problems("gait demo knee-fsm", options, ints))
    kw = {k: int(v) for k, v in options.items() if k != "policy"}
    if quick:
        kw.setdefault("session_updates", 12)
    return run_demo(
        out,
        seed=seed,
        log=log,
        episodes=kw.get("episodes", 3),
        sessions=kw.get("sessions", 4),
        training_subjects=[s % 4 for s in range(kw.get("sessions", 4))],
        session_updates=kw.get("session_updates", 70),
        updates=kw.get("updates", 10),
        hold_updates=kw.get("hold_updates", 30),
        policy=str(pol),
    ).status


def _policy_names() -> list[str]:
    """Every name ``policy=`` accepts, sorted."""
    return sorted({*POLICIES, *POLICY_ALIASES})


def _pass_interval(k: int, n: int) -> dict[str, Any]:
    """The 95 % Clopper–Pearson interval of ``k`` passing episodes of ``n``, with a ``text``."""
    from gaitdata.stats import clopper_pearson

    ci = clopper_pearson(k, n, 0.95)
    return {"passed": k, "episodes": n, **ci.to_dict(), "text": f"[{ci.low:.2f}, {ci.high:.2f}]"}


def _acclimation_comparison(rep: Any, seed: int) -> dict[str, Any]:
    """Initial and final |peak error| (°) and |duration error| (%) per phase, mean ± SD over the
    episodes, from 20-cycle acclimation walks at each episode's initial and final impedance
    (:func:`.acclimation.acclimation_errors`, seeds :func:`.acclimation.acclimation_seed`),
    beside the paper's (Sec. IV-C), and the pass count with its 95 % interval."""
    from replay.systems.knee_fsm.acclimation import acclimation_errors, acclimation_seed
    from replay.systems.knee_fsm.problem import PHASES

    settings = rep.trajectories.settings
    subjects = [int(s) for s in rep.config["subjects"]]
    before = acclimation_errors(settings[:, 0], subjects, acclimation_seed(seed, 0))
    after = acclimation_errors(settings[:, -1], subjects, acclimation_seed(seed, 1))

    def ms(a: Any) -> list[float]:
        return [float(np.nanmean(a)), float(np.nanstd(a))]

    phases = {
        p: {
            "initial_deg": ms(np.degrees(np.abs(before[:, 2 * i]))),
            "final_deg": ms(np.degrees(np.abs(after[:, 2 * i]))),
            "initial_duration_pct": ms(100 * np.abs(before[:, 2 * i + 1])),
            "final_duration_pct": ms(100 * np.abs(after[:, 2 * i + 1])),
            "paper_initial_deg": list(PAPER_INITIAL_PEAK_ERROR_DEG[p]),
            "paper_final_deg": list(PAPER_FINAL_PEAK_ERROR_DEG[p]),
        }
        for i, p in enumerate(PHASES)
    }
    passed = [bool(v) for v in rep.episode_passed()]
    return {
        "cycles": ACCLIMATION_CYCLES,
        "seeds": [acclimation_seed(seed, 0), acclimation_seed(seed, 1)],
        "phases": phases,
        "pass_interval_95": _pass_interval(sum(passed), len(passed)),
    }
