"""`make mutate GROUPS=...` rewrites only the rows and survivors of the groups it ran.

On a fresh clone there is no ``.cache/mutate/results.json``, so the doc's other modules must keep
their rows and survivor lists (before, one group's run there deleted every other module's row).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

HERE = Path(__file__).resolve().parent


def _run_module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("mutation_run", HERE / "run.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _region(run: ModuleType) -> str:
    text = (HERE.parents[1] / "docs" / "mutation.md").read_text()
    _, _, rest = text.partition(run.BEGIN)
    region, _, _ = rest.partition(run.END)
    return str(region)


def test_render_without_results_reproduces_the_committed_region() -> None:
    run = _run_module()
    region = _region(run)
    rows, _ = run.parse_region(region)
    assert "replay/gates.py" in rows and "learners/tiers.py" in rows
    assert run.render({}, region).strip() == region.strip()


def test_one_group_replaces_only_its_own_row_and_survivors() -> None:
    run = _run_module()
    region = _region(run)
    result = {"module": "learners/tiers.py", "tests": ["tests/learners/test_tiers.py"],
              "total": 4, "killed": 3, "counts": {"survived": 1},
              "survivors": {"learners.tiers.x_step__mutmut_1": "--- a\n+++ b\n-a = 1\n+a = 2\n"}}
    out = run.render({"tiers": result}, region)
    rows, sections = run.parse_region(out)
    rows0, sections0 = run.parse_region(region)
    assert set(rows) == set(rows0)
    assert [m for m in rows if rows[m] != rows0[m]] == ["learners/tiers.py"]
    assert rows["learners/tiers.py"].split(" | ")[2:6] == ["4", "3", "1 (0)", "0"]
    assert "75.0 %" in rows["learners/tiers.py"]
    assert [m for m in sections if sections[m] != sections0.get(m)] == ["learners/tiers.py"]
    assert "+a = 2" in sections["learners/tiers.py"]
