"""The cost of reading MAT v5 / C3D files in a forked child (``gaitdata.sources._lab_isolate``).

One run, modes interleaved: for each real file in ``/work/shared/data/gait`` (the Falisse MAT v5
struct file, 0.9 MB; the Vicon treadmill C3D trial, 3.6 MB), ``REPS`` pairs of clean
``gait ingest`` processes, one with the child read and one with ``GAITDATA_READ_IN_PROCESS=1``,
in alternating order; each process ingests the file twice (the first ingest of a fresh process:
lazy imports and a cold allocator, as a user's single-file run; the second: as each further file
of a many-file run). Timed: each ``main(["ingest", …])`` call (interpreter start excluded),
wall and CPU (the process and its reaped children, i.e. the reader's child). Printed: the mean
paired difference (child − in-process) with a 95 % t-interval, and the medians.

    python bench/bench_reader_isolation.py [REPS]
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data" / "gait"
if not DATA.is_dir():
    DATA = Path("/work/shared/data/gait")
MAT_MAPPING = """fps = 100
[time]
topic = "ExperimentalData.Q.subject1.Qs"
rate_hz = 100
[features."observation.state"]
knee = { topic = "ExperimentalData.Q.subject1.Qs", field = "mean[9]" }
"""
DRIVER = r"""
import json, resource, sys, time
from gaitdata.cli import main
def cpu():
    a = resource.getrusage(resource.RUSAGE_SELF); b = resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime
res = {}
for run in ("first", "second"):
    args = sys.argv[1:]
    args[args.index("--out") + 1] += run
    c0, w0 = cpu(), time.perf_counter()
    status = main(args)
    res[run] = {"status": status, "wall_s": time.perf_counter() - w0, "cpu_s": cpu() - c0}
print(json.dumps(res))
"""


def one(src: Path, mapping: Path, in_process: bool, tmp: Path) -> dict[str, dict[str, float]]:
    out = tmp / f"ds-{os.urandom(4).hex()}"
    env = dict(os.environ)
    env.pop("GAITDATA_READ_IN_PROCESS", None)
    if in_process:
        env["GAITDATA_READ_IN_PROCESS"] = "1"
    r = subprocess.run([sys.executable, "-c", DRIVER, "ingest", str(src), "--mapping",
                        str(mapping), "--out", str(out), "--no-progress"],
                       env=env, capture_output=True, text=True, check=True)
    res: dict[str, dict[str, float]] = json.loads(r.stdout.strip().splitlines()[-1])
    assert all(v["status"] == 0 for v in res.values()), r.stderr
    return res


def t95(d: list[float]) -> tuple[float, float]:
    from scipy import stats

    m = statistics.fmean(d)
    h = stats.t.ppf(0.975, len(d) - 1) * statistics.stdev(d) / len(d) ** 0.5
    return m, h


def main() -> None:
    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    with tempfile.TemporaryDirectory(prefix="gaitdata-bench-iso-") as t:
        tmp = Path(t)
        (tmp / "mat.toml").write_text(MAT_MAPPING)
        cases = [("MAT v5", DATA / "falisse3dpredictsim_ExperimentalData.mat", tmp / "mat.toml"),
                 ("C3D", DATA / "gaitalytics_treadmill_events.c3d",
                  REPO / "datasets" / "gaitalytics-treadmill-c3d" / "mapping.toml")]
        for name, src, mapping in cases:
            one(src, mapping, False, tmp)  # warm the page cache
            rows: dict[bool, list[dict[str, dict[str, float]]]] = {False: [], True: []}
            for i in range(reps):
                for mode in ((False, True) if i % 2 else (True, False)):
                    rows[mode].append(one(src, mapping, mode, tmp))
            for run in ("first", "second"):
                for key in ("wall_s", "cpu_s"):
                    c_ = [r[run][key] * 1e3 for r in rows[False]]
                    p_ = [r[run][key] * 1e3 for r in rows[True]]
                    m, h = t95([a - b for a, b in zip(c_, p_, strict=True)])
                    print(f"{name:6s} {run:6s} ingest {key[:-2]:4s}: child - in-process = "
                          f"{m:+.1f} ms ± {h:.1f} (95 % t, {reps} pairs); median child "
                          f"{statistics.median(c_):.0f} ms, in-process "
                          f"{statistics.median(p_):.0f} ms")


if __name__ == "__main__":
    main()
