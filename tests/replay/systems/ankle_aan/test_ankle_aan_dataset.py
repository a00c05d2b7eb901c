"""ankle-aan sessions as a LeRobot v3.0 dataset (issue 30 item 5): one frame per stride, read back
by `gait fit adhdp DATASET` through the ``ankle-aan.tuples`` hook.

Known answers: the protocol's own per-stride rows (``ProtocolResult.strides``) and its
``tuples()``, computed by the protocol, not through the dataset."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import learners
from gaitdata.tuples import extract
from replay.systems.ankle_aan.record import STRIDE_FPS, stride_tuples, write_stride_dataset


@pytest.fixture(scope="module")
def protocol() -> Any:
    from replay.systems.ankle_aan.physics import AnkleSimConfig
    from replay.systems.ankle_aan.protocol import run_protocol

    cfg = AnkleSimConfig(baseline_s=16.0, train_s=30.0, post_s=16.0, ramp_s=8.0, analysis_s=8.0,
                         n_train=2)
    return run_protocol(learners.ADHDP(seed=0), n_subjects=2, seed=1, config=cfg, control=False)


def test_one_frame_per_stride_and_tuples_equal_the_protocols(protocol: Any, tmp_path: Path
                                                             ) -> None:
    ds = write_stride_dataset(protocol, tmp_path / "ds")
    rows = [r for t in ("T1", "T2") for r in protocol.strides[t][:2]]
    assert ds.fps == STRIDE_FPS and ds.num_episodes == 4
    assert ds.num_frames == sum(r.shape[0] for r in rows)
    np.testing.assert_array_equal(ds.to_numpy("observation.state"),
                                  np.vstack([r[:, :3] for r in rows]))
    np.testing.assert_array_equal(ds.to_numpy("cost"), np.concatenate([r[:, 3] for r in rows]))
    assert ds.episode_metadata(2) == {"trial": "T2", "walker": 0, "group": "learning",
                                      "subject": int(protocol.subject_ids[0])}
    assert ds.units("observation.state") == ["1", "rad", "rad"]
    want = protocol.tuples()
    for got in (stride_tuples(ds), extract(ds)):  # the hook, found by the action's names
        for k in ("x", "u", "x_next", "cost", "episode"):
            np.testing.assert_array_equal(getattr(got, k), getattr(want, k), err_msg=k)
    assert (tmp_path / "ds" / "README.md").read_text().count("assisted walking") >= 2


def test_gait_fit_adhdp_reads_the_dataset(protocol: Any, tmp_path: Path, run_gait: Any) -> None:
    write_stride_dataset(protocol, tmp_path / "ds")
    protocol.tuples().save(tmp_path / "strides.parquet")
    (tmp_path / "adhdp.toml").write_text("epochs = 2\nseed = 3\nx_scale = [0.05, 0.05, 0.05]\n")
    fitted = []
    for data in ("ds", "strides.parquet"):
        status, out, err = run_gait("fit", "adhdp", tmp_path / data, "--config",
                                    tmp_path / "adhdp.toml", "--out", tmp_path / f"p-{data}",
                                    "--json")
        assert status == 0, err
        assert json.loads(out)["strides_learned"] == 2 * len(protocol.tuples())
        fitted.append(learners.load(tmp_path / f"p-{data}"))
    x = protocol.tuples().x
    np.testing.assert_array_equal(fitted[0].predict(x), fitted[1].predict(x))
    # a dataset of another system is refused with the reason, nothing written
    from gaitdata.lerobot import write_example_dataset

    write_example_dataset(tmp_path / "knee")
    status, _, err = run_gait("fit", "adhdp", tmp_path / "knee", "--out", tmp_path / "x")
    assert status == 2 and "tuples" in err and not (tmp_path / "x").exists()
