"""The committed PPO bench results (bench/results/transtibial_ppo.jsonl) and the docs table made
from them: consistent with each other and with themselves (no training here)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

from gaitdata.stats import wilson

ROOT = Path(__file__).resolve().parents[4]


def _bench() -> ModuleType:
    name = "bench_transtibial_ppo_under_test"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / "bench_transtibial_ppo.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_the_docs_table_is_the_one_the_committed_results_make() -> None:
    bench = _bench()
    text = bench.DOCS.read_text(encoding="utf-8")
    region = text[text.index(bench.BEGIN) + len(bench.BEGIN):text.index(bench.END)]
    assert region.strip("\n") == bench.docs_region(bench.load_results())


def test_every_committed_cell_is_consistent_with_itself() -> None:
    bench = _bench()
    results = bench.load_results()
    assert results, "no committed PPO bench result"
    names = set(bench.grid("enhanced") + bench.grid("plain") + bench.named_cells("enhanced")
                + bench.named_cells("plain"))
    seen: set[str] = set()
    every = {**bench.START, **bench.BUDGETS}
    for r in results:
        assert r["cell"] in names and r["cell"] not in seen
        seen.add(r["cell"])
        variant, budget, condition, oset, seed = r["cell"].split("/")
        assert (r["variant"], r["condition"], r["observation_set"], f"s{r['seed']}") == (
            variant, condition, oset, seed)
        assert r["budget_steps"] == every[budget] <= r["trained_steps"]
        steps, fell = r["steps_before_fall"], r["fell"]
        assert len(steps) == len(fell) == r["episodes"] == len(r["eval_seeds"])
        assert all((s < r["max_steps"]) == f for s, f in zip(steps, fell, strict=True))
        assert r["falls"] == sum(fell)
        ci = wilson(r["falls"], r["episodes"])
        assert r["falls_wilson95"] == [round(ci.low, 4), round(ci.high, 4)]
        assert r["mean_steps_before_fall"] == float(np.mean(steps))
