"""Benchmark: the exported C step against the Python ``predict``, per learner, and the footprint.

Policies (seeds fixed before the first run): the three demos' own policies (``gait demo knee-fsm |
hip-lift | ankle-aan --quick --out DIR``, seed 0: the knee's per-phase quadratic policy with its
safe-range projection, the hip-lift GMR, the ankle ADHDP pretrained actor), the behaviour-cloning
MLP and a plain quadratic policy fitted on their ``example_data(0)``, and a Bayesian-optimisation
session of 10 trials on (x − 0.4)² (seed 0). Each is exported to C in double and in float.

Per learner:

- C step: a harness compiled with the export (``-O2``) calls ``NAME_step`` on the test vectors in
  a loop (``clock_gettime``, ≥ 0.2 s, best of 3) — the per-call time on this machine without
  Python; also one row through ctypes (``learners.load(EXPORT).predict``), which is what replay
  pays;
- Python: ``predict`` on one state (best of 3 × 200 calls; the knee with the settings in force, as
  the replay calls it);
- footprint: text / data / bss of the object compiled with the issue's flags (read from the ELF)
  and the stack of the step function (``-fstack-usage``).

With ``--replay`` it also replays every demo policy and its export at the same seed and reports
the largest difference of the per-episode states, settings and actions and whether every gate
result is the same (knee-fsm: 3 episodes, the defaults; hip-lift: 2 episodes; ankle-aan: 2
subjects, ``online=false``, shortened protocol).

    nice -n 10 .venv/bin/python bench/bench_export.py [--work DIR] [--replay]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

GAIT = [sys.executable, "-m", "gaitdata.cli"]

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "gait_policy.h"
#include "test_vectors.h"
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
                          return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec; }
int main(void) {
    static gait_policy_real x[GAIT_POLICY_TV_N][GAIT_POLICY_N_IN_ARR];
    gait_policy_real u[GAIT_POLICY_N_OUT];
    gait_policy_state st;
    double best = 1e30, sink = 0;
    int r, i, rep;
    for (r = 0; r < GAIT_POLICY_TV_N; ++r)
        for (i = 0; i < GAIT_POLICY_N_IN_ARR; ++i)
            x[r][i] = (gait_policy_real)GAIT_POLICY_TV_X[r][i];
    for (rep = 0; rep < 3; ++rep) {
        long calls = 0;
        double t0 = now(), t;
        do {
            for (r = 0; r < GAIT_POLICY_TV_N; ++r) {
                if (calls % 64 == 0) gait_policy_init(&st, 0);
                gait_policy_step(&st, x[r], u);
                sink += (double)u[0];
                ++calls;
            }
            t = now() - t0;
        } while (t < 0.2);
        if (t / (double)calls < best) best = t / (double)calls;
    }
    printf("%.6e %g\n", best, sink);
    return 0;
}
"""


def _gait(*args: str) -> None:
    subprocess.run([*GAIT, *args], check=True, stdout=subprocess.DEVNULL)


def demos(work: Path) -> dict[str, Path]:
    out = {}
    for name, rel in (("knee-fsm", "policy"), ("hip-lift", "policy"),
                      ("ankle-aan", "policies/adhdp-pretrained")):
        d = work / f"demo-{name}"
        if not (d / rel / "policy.json").is_file():
            _gait("demo", name, "--quick", "--out", str(d))
        out[name] = d / rel
    return out


def small(work: Path) -> dict[str, Path]:
    import torch

    import learners

    torch.set_num_threads(1)
    out = {}
    for cls in (learners.BehaviourCloning, learners.QuadraticPolicyIteration):
        ex = cls.example_data(0)
        out[cls.__name__] = cls(**ex.params).fit(ex.data).save(work / f"fit-{cls.__name__}")
    opt = learners.BayesianOptimizer(bounds=[(0.1, 1.0)], seed=0)
    for _ in range(10):
        x = opt.ask()
        opt.tell(x, float((x[0] - 0.4) ** 2))
    (work / "bo").mkdir(exist_ok=True)
    opt.save(work / "bo" / "state.json")
    out["BayesianOptimizer"] = work / "bo"
    return out


def c_step_time(folder: Path) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "h.c").write_text(HARNESS, encoding="utf-8")
        exe = Path(tmp) / "h"
        subprocess.run(["cc", "-std=c99", "-O2", "-I", str(folder), str(folder / "gait_policy.c"),
                        str(Path(tmp) / "h.c"), "-o", str(exe), "-lm"], check=True)
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[0])


def python_time(policy: Path, manifest: dict[str, Any]) -> float | None:
    import learners

    uses = manifest["uses_settings"]
    if (policy / "state.json").is_file():
        return None  # a constant: Python has nothing to compute per call
    else:
        pol = learners.load(policy)
        x = np.zeros(manifest["n_in"])
        s = None
        if uses:
            from gaitdata.problems import get_problem

            s = get_problem(manifest["problem"]).nominal
        fn = (lambda: pol.predict(x, settings=s)) if uses else (lambda: pol.predict(x))
    fn()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(200):
            fn()
        best = min(best, (time.perf_counter() - t0) / 200)
    return float(best)


def replay_equality(work: Path, demo: dict[str, Path]) -> list[dict[str, Any]]:
    runs = {
        "knee-fsm": ["--sim", "knee-fsm"],
        "hip-lift": ["--sim", "hip-lift", "--episodes", "2"],
        "ankle-aan": ["--sim", "ankle-aan", "--episodes", "2", "--set", "online=false",
                      "--set", "control=false", "--set", "n_train=1", "--set", "train_s=120",
                      "--set", "baseline_s=60", "--set", "post_s=60", "--set", "ramp_s=10",
                      "--set", "analysis_s=40"],
    }
    rows = []
    for name, args in runs.items():
        docs = []
        for pol in (demo[name], work / f"export-{name}-double"):
            out = subprocess.run([*GAIT, "replay", str(pol), "--seed", "0", "--json", *args],
                                 capture_output=True, text=True)
            docs.append(json.loads(out.stdout))
        a, b = docs
        same_gates = [(g["name"], g["passed"], g["n_violations"]) for g in a["gates"]] == \
            [(g["name"], g["passed"], g["n_violations"]) for g in b["gates"]]
        worst = 0.0
        for ea, eb in zip(a["episodes"], b["episodes"], strict=True):
            same_gates &= (ea["passed"], ea["failed_gates"], ea["updates_to_converge"]) == \
                (eb["passed"], eb["failed_gates"], eb["updates_to_converge"])
            for key in ("state", "settings", "actions"):
                va, vb = np.asarray(ea[key], float), np.asarray(eb[key], float)
                ok = ~np.isnan(va)
                same_gates &= bool(np.array_equal(np.isnan(va), np.isnan(vb)))
                if ok.any():
                    worst = max(worst, float(np.max(np.abs(va[ok] - vb[ok]))))
        rows.append({"sim": name, "episodes": len(a["episodes"]), "same_gates": same_gates,
                     "passed": a["passed"], "max_abs_diff": worst})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", type=Path, default=None, help="folder for demos and exports")
    ap.add_argument("--replay", action="store_true", help="also replay demo policy vs export")
    args = ap.parse_args()
    from learners.export import export_policy

    work = args.work or Path(tempfile.mkdtemp(prefix="bench-export-"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sources = {**demos(work), **small(work)}
    rows = []
    for label, path in sources.items():
        for real in ("double", "float"):
            res = export_policy(path, work / f"export-{label}-{real}", real=real)
            man, fp = res.manifest, res.manifest["footprint"]
            rows.append({
                "policy": label, "learner": man["learner"], "real": real,
                "c_step_s": c_step_time(res.folder),
                "ctypes_row_s": man["timing"]["export_ctypes_call_s"],
                "python_s": python_time(path, man) if real == "double" else None,
                "text": fp["text_bytes"], "data": fp["data_bytes"], "bss": fp["bss_bytes"],
                "stack": fp["stack_step_bytes"], "vectors": man["check"]["test_program"],
            })
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    print("| policy | learner | real | C step | one row via ctypes | Python predict | "
          "speed-up | text B | data B | bss B | step stack B | test vectors |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    py: dict[str, float] = {}
    for r in rows:
        if r["python_s"] is not None:
            py[r["policy"]] = r["python_s"]
        p = py.get(r["policy"])
        err = r["vectors"].split("max relative error ")[-1]
        p_text = f"{p * 1e6:.3g} µs" if p else "–"
        ratio = f"{p / r['c_step_s']:.0f}×" if p else "–"
        print(f"| {r['policy']} | {r['learner']} | {r['real']} | {r['c_step_s'] * 1e6:.3g} µs | "
              f"{r['ctypes_row_s'] * 1e6:.3g} µs | {p_text} | {ratio} | {r['text']} | "
              f"{r['data']} | {r['bss']} | {r['stack']} | {err} |")
    if args.replay:
        print("\n| sim | episodes | same gate results | all passed | max |Δ| state/settings/"
              "actions |")
        print("|---|---|---|---|---|")
        for r in replay_equality(work, sources):
            print(f"| {r['sim']} | {r['episodes']} | {r['same_gates']} | {r['passed']} | "
                  f"{r['max_abs_diff']:.3g} |")
    print(f"\n(total {time.perf_counter() - t0:.0f} s; work folder {work})")


if __name__ == "__main__":
    main()
