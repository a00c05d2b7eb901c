"""``gait view --save`` on the knee demo's dataset, read back with rerun's own API.

The dataset is what ``gait demo knee-fsm`` records and ingests (its simulator, ROS 2 MCAP bag and
recipe datasets/knee-fsm-sim/mapping.toml), at 1 session × 1 update × 6 cycles instead of the
demo's 4 × 12 × 7. The saved .rrd is served by ``rerun.server.Server`` and read back as a
dataframe through the catalog client; entities and values are checked against the dataset and
against ``gaitdata.gait.segment`` (the cycle table ``gait cycles`` prints).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rerun as rr

from gaitdata.gait import segment
from gaitdata.lerobot import Dataset


@pytest.fixture(scope="module")
def knee_demo_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from gaitdata.pipeline import ingest
    from replay.systems.knee_fsm.demo import recipe_path
    from replay.systems.knee_fsm.record import record_sessions

    out = tmp_path_factory.mktemp("knee-demo")
    written = record_sessions(out / "recording", sessions=1, fmt="mcap", seed=0, updates=1,
                              cycles_per_update=6, subjects=[0])
    bag = Path(written.path)
    sources = [bag] if bag.is_file() or (bag / "metadata.yaml").is_file() else sorted(
        p for p in bag.iterdir() if p.suffix == ".mcap" or (p / "metadata.yaml").is_file())
    ingest(sources, mapping=recipe_path(), out=out / "dataset", progress=False)
    return out / "dataset"


def _read_back(path: Path) -> Any:
    with rr.server.Server(datasets={"view": [str(path)]}) as server:
        client = server.client()
        dataset = client.get_dataset("view")
        frame = dataset.reader(index="time").to_pandas()
        del dataset, client
        return frame


def _column(df: Any, entity: str, component: str) -> tuple[np.ndarray, list[Any]]:
    col = f"/{entity}:{component}"
    rows = df[df[col].notna()]
    t = rows["time"].to_numpy().astype("timedelta64[ns]").astype(np.int64) / 1e9
    return t, [v[0] if len(v) else None for v in rows[col]]


def test_view_save_reads_back(knee_demo_dataset: Path, tmp_path: Path, run_gait: Any) -> None:
    rrd = tmp_path / "knee.rrd"
    status, out, err = run_gait("view", knee_demo_dataset, "--episode", "0", "--save", rrd,
                                "--problem", "knee-fsm")
    assert status == 0, err
    assert rrd.is_file() and "saved" in out
    ds = Dataset.open(knee_demo_dataset)
    df = _read_back(rrd)
    # every feature dimension as a series, values equal the dataset's
    t_ds = np.asarray(ds.to_numpy("timestamp", episodes=[0]), dtype=np.float64)
    names = ds.dim_names("observation.state")
    assert names
    for j, dim in enumerate(names):
        t, v = _column(df, f"episode_0/features/observation.state/{dim}", "Scalars:scalars")
        want = np.asarray(ds.to_numpy("observation.state", episodes=[0]))[:, j]
        np.testing.assert_allclose(t, t_ds, atol=1e-6)
        np.testing.assert_array_equal(np.asarray(v, dtype=np.float64),
                                      want.astype(np.float64))
    # the unit travels with the series
    unit_cols = [c for c in df.columns if c.startswith("/episode_0/features/observation.state/")
                 and c.endswith(":SeriesLines:names")]
    assert len(unit_cols) == len(names)
    # events, cycles and per-cycle metrics equal the cycle table
    cyc = segment(ds, problem="knee-fsm")
    cyc = cyc[cyc["episode"] == 0]
    assert len(cyc) >= 3
    t_hs, texts = _column(df, "episode_0/events/heel_strike", "TextLog:text")
    np.testing.assert_allclose(np.sort(t_hs), np.sort(cyc["heel_strike_s"].to_numpy(float)),
                               atol=1e-6)
    assert set(texts) == {"heel strike"}
    t_span, spans = _column(df, "episode_0/cycles/span", "TextLog:text")
    assert len(spans) == len(cyc) and all(str(s).startswith("cycle ") for s in spans)
    np.testing.assert_allclose(np.sort(t_span), np.sort(cyc["start_s"].to_numpy(float)),
                               atol=1e-6)
    _, phase_names = _column(df, "episode_0/phases/span", "TextLog:text")
    assert set(phase_names) <= {"STF", "STE", "SWF", "SWE"} and len(set(phase_names)) >= 2
    metric = "duration_s"
    t_m, v_m = _column(df, f"episode_0/cycles/metrics/{metric}", "Scalars:scalars")
    order = np.argsort(t_m)
    np.testing.assert_allclose(np.asarray(v_m, dtype=float)[order],
                               cyc.sort_values("start_s")[metric].to_numpy(float), rtol=1e-12)


def test_view_bad_episode_exits_2(knee_demo_dataset: Path, tmp_path: Path,
                                  run_gait: Any) -> None:
    rrd = tmp_path / "x.rrd"
    status, _, err = run_gait("view", knee_demo_dataset, "--episode", "9", "--save", rrd)
    assert status == 2 and "--episode [9]" in err and not rrd.exists()
    assert len(err.strip().splitlines()) == 1
