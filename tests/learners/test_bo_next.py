"""``gait bo suggest`` from the stored next.json prints exactly what computing it prints.

init/observe store the next suggestion under the hash of state.json (issue 31: start-up); the
test runs sessions of several configurations and compares, after every trial, the stored path's
output with the computed path's (next.json removed) and with ``ask`` of the reloaded optimiser.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from learners import load_optimizer
from tests.learners.test_bo_cli import _f

CONFIGS = {
    "pi": "",
    "ei-max": 'acquisition = "ei"\nxi = 0.01\nn_initial = 3\n',
    "lcb-posterior": 'acquisition = "lcb"\nincumbent = "posterior_mean"\nn_initial = 2\nseed = 7\n',
    "greedy": 'optimizer = "greedy"\nstep = 0.1\nx0 = 0.5\n',
    "pi-2d": "n_initial = 3\n",
}


def _suggest_both(run_gait, s: Path) -> str:  # type: ignore[no-untyped-def]
    assert (s / "next.json").is_file()
    code, stored = run_gait("bo", "suggest", s)[:2]
    assert isinstance(stored, str)
    assert code == 0
    (s / "next.json").unlink()
    code, computed, _ = run_gait("bo", "suggest", s)
    assert code == 0
    assert stored == computed
    opt = load_optimizer(s / "state.json")
    assert json.loads((s / "next.json").read_text())["x"] == [float(v) for v in opt.ask()]
    return stored


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_stored_suggestion_equals_the_computed_one(run_gait, tmp_path: Path,  # type: ignore[no-untyped-def]
                                                   name: str) -> None:
    cfg = tmp_path / "bo.toml"
    cfg.write_text(CONFIGS[name])
    s = tmp_path / name
    extra = ["--maximize"] if name.endswith("max") else []
    bounds = ["--bounds", "0.1", "1.0"] + (["--bounds", "-1", "1"] if name == "pi-2d" else [])
    assert run_gait("bo", "init", s, *bounds, *extra, "--config", cfg)[0] == 0
    for _ in range(7 if name == "pi-2d" else 8):
        out = _suggest_both(run_gait, s)
        x = [float(v) for v in out.split("try x = ")[1].split()]
        y = _f(x[0]) + (0.3 * x[1] ** 2 if len(x) > 1 else 0.0)
        assert run_gait("bo", "observe", s, "--x", *x, "--y", y)[0] == 0


def test_a_stale_or_damaged_next_file_is_ignored(run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    s = tmp_path / "s"
    assert run_gait("bo", "init", s, "--bounds", "0.1", "1.0", "--config",
                    _write(tmp_path / "c.toml", "n_initial = 2\n"))[0] == 0
    for x in (0.2, 0.9):
        assert run_gait("bo", "observe", s, "--x", x, "--y", _f(x))[0] == 0
    truth = run_gait("bo", "suggest", s)[1]
    doc = json.loads((s / "next.json").read_text())
    # another trial written by something that does not update next.json: the hash differs
    state = json.loads((s / "state.json").read_text())
    state["trials"].append({"x": [0.5], "y": _f(0.5)})
    (s / "state.json").write_text(json.dumps(state, indent=1) + "\n")
    (s / "next.json").write_text(json.dumps(doc))
    after = run_gait("bo", "suggest", s)[1]
    assert after.startswith("trial 4 ") and after != truth
    x = load_optimizer(s / "state.json").ask()[0]
    assert math.isclose(float(after.split()[-1]), float(f"{x:.6g}"))
    (s / "next.json").write_text("{not json")
    assert run_gait("bo", "suggest", s)[1] == after


def _write(p: Path, text: str) -> Path:
    p.write_text(text)
    return p


def test_suggest_from_the_stored_file_imports_nothing_heavy(tmp_path: Path) -> None:
    s = tmp_path / "s"
    code = "import sys; from gaitdata.cli import main; sys.exit(main(sys.argv[1:]))"
    run = [sys.executable, "-c", code]
    subprocess.run([*run, "bo", "init", str(s), "--bounds", "0.1", "1.0"], check=True,
                   capture_output=True)
    probe = (code.replace("sys.exit(main(sys.argv[1:]))", "main(sys.argv[1:]); ")
             + "print(sorted(m for m in ('numpy', 'scipy', 'sklearn', 'pandas') if m in "
             "sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe, "bo", "suggest", str(s)], check=True,
                         capture_output=True, text=True).stdout.splitlines()
    assert out[0].startswith("trial 1 (initial design): try x = ") and out[-1] == "[]"
