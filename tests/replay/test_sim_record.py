"""Simulated sessions as real ROS bags: read back with rosbags; counts, rates and values."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from gaitdata.errors import ConfigError
from replay.bags import LATENCY_NS
from replay.systems.knee_fsm.physics import SAFE_RANGE, KneeFSMBatch, SimConfig
from replay.systems.knee_fsm.problem import ACTION_NAMES, PHASES, TABLE_I_BOUNDS
from replay.systems.knee_fsm.record import RecordSummary, record_sessions

REPO = Path(__file__).resolve().parents[2]
RECIPE = REPO / "datasets" / "knee-fsm-sim" / "mapping.toml"
KW = {"sessions": 2, "seed": 4, "updates": 3, "cycles_per_update": 2, "subject": 1}
NAMES = {"mcap": "s.mcap", "db3": "s.db3", "bag": "s.bag"}


def _read(path: Path) -> dict[str, Any]:
    """Every message of the bag as columns per topic (header stamp, log time, values)."""
    out: dict[str, dict[str, list[Any]]] = {}
    with AnyReader([path]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, t_log, raw in reader.messages():
            msg: Any = reader.deserialize(raw, conn.msgtype)
            col = out.setdefault(conn.topic, {"log": [], "stamp": [], "v": []})
            col["log"].append(t_log)
            if hasattr(msg, "header"):
                col["stamp"].append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            if conn.topic == "/knee/joint_states":
                assert list(msg.name) == ["knee"]
                col["v"].append((msg.position[0], msg.velocity[0], msg.effort[0]))
            elif conn.topic == "/load_cell":
                col["v"].append((msg.wrench.force.z, msg.wrench.force.x, msg.wrench.torque.z))
            elif conn.topic == "/impedance":
                col["v"].append(np.asarray(msg.data).copy())
            else:
                col["v"].append(msg.data)
    cols = {k: {f: np.asarray(v) for f, v in c.items()} for k, c in out.items()}
    return {"counts": counts, "types": types, "cols": cols}


@pytest.fixture(scope="module")
def bags(
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[str, tuple[RecordSummary, dict[str, Any]]]:
    root = tmp_path_factory.mktemp("sim_bags")
    result = {}
    for fmt, name in NAMES.items():
        summary = record_sessions(root / name, fmt=fmt, **KW)  # type: ignore[arg-type]
        result[fmt] = (summary, _read(root / name))
    return result


@pytest.mark.parametrize("fmt", list(NAMES))
def test_counts_types_and_rates(bags: dict[str, Any], fmt: str) -> None:
    summary, bag = bags[fmt]
    assert bag["counts"] == summary.messages
    assert bag["types"] == {
        "/knee/joint_states": "sensor_msgs/msg/JointState",
        "/load_cell": "geometry_msgs/msg/WrenchStamped",
        "/impedance": "std_msgs/msg/Float64MultiArray",
        "/fsm/state": "std_msgs/msg/Int32",
    }
    js, lc = bag["cols"]["/knee/joint_states"], bag["cols"]["/load_cell"]
    np.testing.assert_array_equal(js["log"] - js["stamp"], LATENCY_NS)
    np.testing.assert_array_equal(lc["log"] - lc["stamp"], LATENCY_NS)
    d_js = np.diff(js["stamp"])
    gaps = d_js > 1_000_000_000
    assert gaps.sum() == KW["sessions"] - 1  # sessions are separated by one silence each
    assert d_js[gaps].min() > 4_000_000_000
    assert d_js[~gaps].max() <= 2_000_000  # >= 500 Hz
    d_lc = np.diff(lc["stamp"])
    assert np.all(np.abs(d_lc[d_lc < 1_000_000_000] - 1_000_000) <= 1)  # 1 kHz
    # every topic is silent during the gap, so gap-based episode splitting sees one gap per topic
    for topic in bag["cols"]:
        d = np.diff(bag["cols"][topic]["log"])
        assert (d > 1_000_000_000).sum() == KW["sessions"] - 1, topic
        assert d[d <= 1_000_000_000].max() <= 100_000_000, topic  # >= 10 Hz inside a session


@pytest.mark.parametrize("fmt", list(NAMES))
def test_values(bags: dict[str, Any], fmt: str) -> None:
    summary, bag = bags[fmt]
    cols = bag["cols"]
    # impedance: the schedule, in ACTION_NAMES order, starting at each session start
    imp = np.stack(cols["/impedance"]["v"])
    assert imp.shape[1] == len(ACTION_NAMES) == 12
    sched = np.concatenate(summary.impedance)
    uniq = imp[np.r_[True, np.any(np.diff(imp, axis=0) != 0, axis=1)]]
    np.testing.assert_array_equal(uniq, sched)
    starts = np.asarray(summary.session_start_ns)
    assert set(starts + LATENCY_NS) <= set(cols["/impedance"]["log"].tolist())
    for s in range(KW["sessions"]):
        assert np.all(summary.impedance[s][0] >= SAFE_RANGE[:, 0])
        assert np.all(summary.impedance[s][0] <= SAFE_RANGE[:, 1])
        steps = np.diff(summary.impedance[s], axis=0)
        bounds = np.concatenate([TABLE_I_BOUNDS[p] for p in PHASES])
        assert np.all(steps >= bounds[:, 0] - 1e-15) and np.all(steps <= bounds[:, 1] + 1e-15)
    # FSM: PHASE_STATE codes advancing STF -> STE -> SWF -> SWE -> STF
    ph = cols["/fsm/state"]["v"].astype(int)
    assert set(np.unique(ph)) == {0, 1, 2, 3}
    changes = np.diff(ph)[np.diff(ph) != 0]
    assert set(changes.tolist()) <= {1, -3}
    # load cell: compression negative, about body weight in stance, zero in swing
    fz = cols["/load_cell"]["v"][:, 0]
    assert fz.max() == 0.0 and -1200.0 < fz.min() < -500.0
    assert np.mean(fz == 0.0) == pytest.approx(0.4, abs=0.05)
    # joint states: the first block equals the simulator's own trace of that subject and impedance
    js = cols["/knee/joint_states"]["v"]
    sim = KneeFSMBatch(1, seed=KW["seed"], subjects=[KW["subject"]])
    _, rec = sim.run_recorded(summary.impedance[0][0], KW["cycles_per_update"])
    m = rec["knee_rad"].shape[1]
    np.testing.assert_array_equal(js[:m, 0], rec["knee_rad"][0])
    np.testing.assert_array_equal(js[:m, 1], rec["knee_vel_rad_s"][0])
    np.testing.assert_array_equal(js[:m, 2], rec["torque_nm"][0])
    assert np.all(np.isfinite(js))


def test_formats_hold_identical_data(bags: dict[str, Any]) -> None:
    ref = bags["mcap"][1]["cols"]
    for fmt in ("db3", "bag"):
        cols = bags[fmt][1]["cols"]
        for topic in ref:
            np.testing.assert_array_equal(
                cols[topic]["log"], ref[topic]["log"], err_msg=f"{fmt} {topic}"
            )
            np.testing.assert_array_equal(
                np.asarray(cols[topic]["v"], dtype=float), np.asarray(ref[topic]["v"], dtype=float)
            )


def test_bag_folder_output_and_refusals(tmp_path: Path) -> None:
    s = record_sessions(tmp_path / "folder", sessions=1, fmt="mcap", updates=0, cycles_per_update=1)
    assert (tmp_path / "folder" / "metadata.yaml").is_file()
    assert _read(tmp_path / "folder")["counts"] == s.messages
    with pytest.raises(ConfigError, match="exists already"):
        record_sessions(tmp_path / "folder", sessions=1, updates=0, cycles_per_update=1)
    with pytest.raises(ConfigError) as err:
        record_sessions(tmp_path / "x.mcap", sessions=0, fmt="zip", cycles_per_update=0)
    assert len(err.value.problems) == 3
    assert not (tmp_path / "x.mcap").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"]  # no temporary left behind


def test_cli_simulate(tmp_path: Path, run_gait: Any) -> None:
    out = tmp_path / "cli.bag"
    status, stdout, _ = run_gait(
        "simulate",
        "knee-fsm",
        "--sessions",
        "1",
        "--out",
        out,
        "--format",
        "bag",
        "--updates",
        "1",
        "--cycles-per-update",
        "1",
        "--seed",
        "2",
        "--json",
    )
    assert status == 0
    info = json.loads(stdout)
    assert info["format"] == "bag" and info["sessions"] == 1
    assert _read(out)["counts"] == info["messages"]
    status, _, stderr = run_gait("simulate", "knee-fsm", "--out", out, "--format", "bag")
    assert status == 2
    assert stderr.strip().startswith("gait simulate: error:") and "exists already" in stderr
    assert "Traceback" not in stderr


def test_recipe_names_the_recorded_topics_and_action_names(bags: dict[str, Any]) -> None:
    recipe = tomllib.loads(RECIPE.read_text())
    assert recipe["fps"] in (200, 500)
    assert 1.0 <= recipe["episode_gap_s"] < 5.0
    feats = recipe["features"]
    assert [k for k in feats["action"] if k != "dtype"] == list(ACTION_NAMES)
    assert feats["action"]["dtype"] == "float64"
    assert all(v["interp"] == "hold" for k, v in feats["action"].items() if k != "dtype")
    assert [k for k in feats["observation.state"] if k != "dtype"] == [
        "knee_angle",
        "knee_velocity",
        "load_z",
    ]
    assert feats["observation.fsm_phase"]["dtype"] == "int64"
    topics = set(bags["mcap"][1]["counts"])
    used = {v["topic"] for f in feats.values() for k, v in f.items() if k != "dtype"}
    assert used == topics


def test_recipe_ingests_the_recording(bags: dict[str, Any], tmp_path: Path) -> None:
    """`gait ingest` with the recipe: one episode per session, the logged values on the frames."""
    import gaitdata

    summary, bag = bags["mcap"]
    ds = gaitdata.ingest([summary.path], mapping=RECIPE, out=tmp_path / "ds", progress=False)
    assert ds.num_episodes == KW["sessions"]
    assert ds.fps == 200
    state = ds.to_numpy("observation.state")
    assert state.shape[1] == 3
    js = bag["cols"]["/knee/joint_states"]
    assert state[:, 0].min() >= js["v"][:, 0].min() - 1e-6
    assert state[:, 0].max() <= js["v"][:, 0].max() + 1e-6
    assert state[:, 2].min() >= 0.0 and state[:, 2].max() > 500.0  # load positive when loaded
    phase = ds.to_numpy("observation.fsm_phase")
    assert set(np.unique(phase).tolist()) == {0, 1, 2, 3}
    act = ds.to_numpy("action")
    uniq = act[np.r_[True, np.any(np.diff(act, axis=0) != 0, axis=1)]]
    sched = np.concatenate(summary.impedance)
    np.testing.assert_allclose(uniq, sched, rtol=0, atol=0)  # float64, hold: exact values
    assert list(ds.features["action"]["names"]) == list(ACTION_NAMES)
    np.testing.assert_array_equal(ds.to_numpy("action.SWF.equilibrium_rad"), act[:, 8])


def test_ingested_cycles_reproduce_the_simulator_errors(tmp_path: Path) -> None:
    """Bag -> recipe -> gaitdata.gait.segment gives the simulator's own per-phase errors.

    Noise-free walking: the last two cycles of each update block are in steady state; the
    segmented dataset (200 fps, load-cell events) must give the simulator's own per-cycle errors
    for them within 0.6° (peak) and 0.8 % of the cycle (duration).
    """
    import gaitdata
    from gaitdata.gait import segment

    cfg = SimConfig(noise=0.0)
    kw = {"sessions": 1, "updates": 2, "cycles_per_update": 4, "seed": 3, "config": cfg}
    s = record_sessions(tmp_path / "q.mcap", **kw)  # type: ignore[arg-type]
    sim = KneeFSMBatch(1, seed=3, config=cfg, subjects=[0])
    ds = gaitdata.ingest([s.path], mapping=RECIPE, out=tmp_path / "ds", progress=False)
    cyc = segment(ds, problem="knee-fsm")
    cols = [f"action.{n}" for n in ACTION_NAMES]
    errs = [f"{p}.{q}" for p in PHASES for q in ("peak_error_rad", "duration_error")]
    for k, imp in enumerate(s.impedance[0]):
        want = sim.run(imp, 4).errors[0, 2:]  # (2, 8) steady-state cycles of block k
        act = cyc[cols].to_numpy(dtype=float)
        rows = cyc[np.all(np.isclose(act, imp, rtol=0, atol=1e-12), axis=1)]
        got = rows[errs].to_numpy(dtype=float)[-2:]
        assert got.shape == (2, 8), k
        np.testing.assert_allclose(got[:, 0::2], want[:, 0::2], atol=0.6 * np.pi / 180)
        np.testing.assert_allclose(got[:, 1::2], want[:, 1::2], atol=0.008)
