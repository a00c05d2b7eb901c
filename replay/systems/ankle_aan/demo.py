"""``gait demo ankle-aan``: the RL assist-as-needed gait-training study on the embedded default.

papers/rl-aan-gait-training-adhdp.txt, Sec. IV, on the ``ankle-aan`` simulator:

1 policy    a fresh, seeded ADHDP actor-critic (γ = 0.2, d = ρ·sigmoid, three-tier Ū_c) saved as
            a policy artifact;
2 protocol  ``replay.validate`` runs B (3 min), T1–T3 (5 min each, the controller learning online
            stride by stride), P (3 min) for 8 simulated subjects with impaired dorsiflexion and
            the same subjects without motor learning (the control group), with the gates;
            then the arms on the same subjects and protocol: fixed widths d = 2°, 10°, 20° and
            training without assistance (``arms`` on);
3 report    report.json (``summary``: subjects, lag_strides, tier_cap_hits, ep_B_mean,
            ep_P_mean, p_ep, control_ep_B_mean, control_ep_P_mean, fall_response_strides,
            climb_back_median_strides, erms_B_mean, erms_P_mean, p_erms, ephi_B_mean,
            ephi_P_mean, p_ephi, arms: {adhdp, fixed_2deg, fixed_10deg, fixed_20deg,
            unassisted}), report.md, Fig. 3, Fig. 4;
4 pre-train the training strides as tuples with their cost (strides.parquet), the same strides as
            a LeRobot v3.0 dataset (``dataset/``, one frame per stride, which ``gait fit adhdp
            dataset`` reads) and an ADHDP fitted offline from them (``gait fit adhdp``'s path),
            saved beside.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gaitdata.errors import ConfigError

__all__ = ["QUICK", "ankle_demo"]

QUICK: dict[str, Any] = {"baseline_s": 40.0, "train_s": 60.0, "post_s": 40.0, "ramp_s": 10.0,
                         "analysis_s": 20.0}
"""``--quick`` protocol durations (s)."""


def ankle_demo(
    out: Path, *, seed: int, quick: bool, options: dict[str, Any], log: Callable[[str], None]
) -> int:
    """Run the demo into ``out``; ``options``: ``episodes`` (subjects, default 8), ``record``
    (write one bag per walker, default false) and any ``ankle-aan`` simulator option. Returns 0
    when every gate passed, 1 otherwise."""
    import learners
    import replay
    from replay.report import write_report
    from replay.simulators import make
    from replay.systems.ankle_aan.problem import (
        ACTION_NAMES,
        STATE_NAMES,
        STATE_SCALE,
        STATE_UNITS,
    )

    opts = dict(options)
    episodes = opts.pop("episodes", 8)
    record = opts.pop("record", False)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(
            f"gait demo ankle-aan: episodes must be an integer >= 1, got {episodes!r}")
    if not isinstance(record, bool):
        raise ConfigError(f"gait demo ankle-aan: record must be true or false, got {record!r}")
    sim_opts = {**(QUICK if quick else {}), "arms": True, **opts}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if record:
        sim_opts["record_dir"] = str(out / "bags")
    sim = make("ankle-aan", sim_opts)
    t0 = time.perf_counter()
    log(f"[1/4] policy: a fresh ADHDP (seed {seed}) -> {out / 'policies' / 'adhdp-initial'}")
    pol = learners.ADHDP(seed=seed).initialize(
        list(STATE_NAMES), ACTION_NAMES[0], list(STATE_SCALE), state_units=list(STATE_UNITS),
        action_unit="rad")
    initial = pol.save(out / "policies" / "adhdp-initial")
    log(f"[2/4] protocol: B, T1–T3, P for {episodes} subjects + control group "
        f"({'quick' if quick else 'full'} durations) ...")
    report = replay.validate(initial, sim, episodes=episodes, seed=seed)
    log(f"      done in {time.perf_counter() - t0:.0f} s")
    files = write_report(report, out / "report")
    log(f"[3/4] report: {', '.join(sorted(p.name for p in files.values()))} in {out / 'report'}")
    res = report.trajectories.extras["protocol"]
    ts = res.tuples()
    strides = ts.save(out / "strides.parquet")
    from replay.systems.ankle_aan.record import write_stride_dataset

    ds_root = out / "dataset"
    prov = ds_root / "meta" / "gaitdata.json"
    if prov.is_file() and '"problem": "ankle-aan"' in prov.read_text(encoding="utf-8"):
        shutil.rmtree(ds_root)  # this demo's dataset from an earlier run into the same folder
    ds = write_stride_dataset(res, ds_root)
    pre = learners.ADHDP(x_scale=list(STATE_SCALE), epochs=2, seed=seed).fit(ts)
    pre.save(out / "policies" / "adhdp-pretrained")
    log(f"[4/4] pre-train: {len(ts)} strides -> {strides.name} and {ds_root.name}/ "
        f"({ds.num_episodes} episodes, {ds.num_frames} frames = strides); offline ADHDP -> "
        f"{out / 'policies' / 'adhdp-pretrained'} (Ū_c {pre.uc_:.0f}, tier {pre.tiers_.tier})")
    for line in report.summary_lines():
        log(line)
    return 0 if report.passed else 1
