"""``make mutate``: mutmut over the modules that decide numbers or verdicts, each module's mutants
run against its own fast unit tests only; writes the score per module and the surviving mutants.

Each group runs in a scratch copy of the project under ``.cache/mutate/<group>/`` (sources, tests
and a ``setup.cfg`` naming that group's module and tests), so the worktree is never touched and a
group's run can be repeated alone: ``python tests/mutation/run.py gates tiers``. mutmut itself lives
in ``.cache/mutmut-env`` (a venv that sees the project venv's packages through a ``.pth`` line, but
not the editable install: the mutated copy must be the one imported).

Output: ``.cache/mutate/results.json`` (every group's counts and survivors) and the generated part
of ``docs/mutation.md`` between the ``<!-- mutate:begin -->`` / ``<!-- mutate:end -->`` markers.
"""

from __future__ import annotations

import fnmatch
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CACHE = REPO / ".cache"
MUTMUT_ENV = CACHE / "mutmut-env"
MUTMUT_VERSION = "3.8.1"
WORK = CACHE / "mutate"
RESULTS = Path(os.environ.get("MUTATE_RESULTS", str(WORK / "results.json")))
DOC = REPO / "docs" / "mutation.md"
BEGIN, END = "<!-- mutate:begin -->", "<!-- mutate:end -->"

# group -> (module mutated, its own fast unit tests)
GROUPS: dict[str, tuple[str, list[str]]] = {
    "gates": ("replay/gates.py", ["tests/replay/test_gates_crafted.py",
                                  "tests/replay/test_gates_both_sides.py"]),
    "tiers": ("learners/tiers.py", ["tests/learners/test_tiers.py"]),
    "events": ("gaitdata/gait/events.py", ["tests/gaitdata/test_gait_events.py",
                                            "tests/gaitdata/test_gait_events_known.py", "-k",
                                            "not c3d and not gaitmap"]),
    "decode": ("gaitdata/sources/ros/_decode.py", ["tests/gaitdata/test_ros_reader.py",
                                                   "tests/gaitdata/test_ros_decode_paths.py"]),
    "stats": ("gaitdata/lerobot/_stats.py", ["tests/gaitdata/test_lerobot_stats_known.py",
                                             "tests/gaitdata/test_lerobot_roundtrip.py", "-k",
                                             "not property_round_trip_with_append"]),
    "bo": ("learners/bo.py", ["tests/learners/test_bo_core.py"]),
    "projection": ("learners/qp.py", ["tests/learners/test_qp_core.py",
                                     "tests/learners/test_safe_range_projection.py",
                                     "tests/learners/test_qpi_qp.py"]),
    "adhdp": ("learners/adhdp.py", ["tests/learners/test_adhdp.py",
                                    "tests/learners/test_adhdp_behaviour.py"]),
    "vector": ("gaitdata/sources/ros/_vector.py", ["tests/gaitdata/test_ros_vector_known.py"]),
    "columnar": ("gaitdata/sources/ros/_columnar.py", ["tests/gaitdata/test_ros_columnar.py",
                                                       "tests/gaitdata/test_ros_decode_paths.py"]),
    "writer": ("gaitdata/lerobot/writer.py", ["tests/gaitdata/test_lerobot_writer_indices.py",
                                              "tests/gaitdata/test_lerobot_writer_carry.py"]),
}
# group -> the mutants run (fnmatch patterns of mutmut's names); a group not listed runs all.
# The writer: its episode / frame / task indices and the meta files, not its I/O plumbing.
# ADHDP: the learner's core (networks, TD / actor steps of a stride, the width map, the guard),
# not its parameter checks, reports, persistence or example data.
ONLY: dict[str, list[str]] = {
    "adhdp": [f"learners.adhdp.{p}__mutmut_*" for p in (
        "x__sigmoid", *(f"x\u01c1ADHDP\u01c1{m}" for m in (
            "_stride", "_critic_step", "_a1", "_c1", "_actor", "_critic", "_logit1",
            "_guard_band", "_width", "predict", "explore_action", "value", "partial_fit",
            "fit")))],
    # The vector decoder: the walk that decides every value and whether a message is handled
    # (primitives, the message walk, key lookup, decode_columns), not the identity watching
    # (``texts``, ``_watch``: which element-change warnings the reader prints) nor ``_matrix``
    # (a faster copy of the same bytes for short messages).
    "vector": [f"gaitdata.sources.ros._vector.{p}__mutmut_*" for p in (
        "x_vector_path", "x__key_list", "x_decode_columns", *(f"x\u01c1_Walk\u01c1{m}" for m in (
            "__init__", "read", "pad", "align", "align_after", "count", "loop_bound", "string",
            "leaf", "numbers", "want_indices", "strings", "message")))],
    "writer": [f"gaitdata.lerobot.writer.{p}__mutmut_*" for p in (
        "x\u01c1DatasetWriter\u01c1add_episode", "x\u01c1DatasetWriter\u01c1_episodes_table",
        "x\u01c1DatasetWriter\u01c1_finalize", "x\u01c1DatasetWriter\u01c1_gaitdata_json",
        "x\u01c1DatasetWriter\u01c1_roll_if_needed", "x\u01c1DatasetWriter\u01c1_load_existing")],
}
COPY = ["gaitdata", "learners", "replay", "tests", "pyproject.toml"]


def ensure_env() -> Path:
    """The mutmut venv (created on first use); returns its python."""
    py = MUTMUT_ENV / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(MUTMUT_ENV)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", f"mutmut=={MUTMUT_VERSION}"],
                       check=True)
    site = MUTMUT_ENV / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    project_site = REPO / ".venv" / "lib" / site.name / "site-packages"
    (site / "site-packages" / "gaitdata_project.pth").write_text(f"{project_site}\n")
    return py


def prepare(group: str) -> Path:
    module, tests = GROUPS[group]
    d = WORK / group
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    for name in COPY:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, d / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(src, d / name)
    lines = "\n    ".join(tests)
    (d / "setup.cfg").write_text(
        "[mutmut]\n"
        f"source_paths = {module}\n"
        f"also_copy =\n    gaitdata\n    learners\n    replay\n    tests\n"
        f"pytest_add_cli_args = -p no:cacheprovider -p no:xdist -x -q\n"
        f"pytest_add_cli_args_test_selection =\n    {lines}\n"
    )
    return d


_DIFFS = """
import json, sys
from mutmut.mutation.diff_apply import find_mutant, get_diff_for_mutant
out = {}
for name in json.load(sys.stdin):
    out[name] = get_diff_for_mutant(name, path=find_mutant(name).path)
print(json.dumps(out))
"""


def _diffs(py: Path, d: Path, env: dict[str, str], names: list[str]) -> dict[str, str]:
    """Each mutant's diff, all in one process (``mutmut show`` is one process per mutant)."""
    if not names:
        return {}
    res = subprocess.run([str(py), "-c", _DIFFS], cwd=d, env=env, input=json.dumps(names),
                         capture_output=True, text=True, check=False)
    if res.returncode != 0:
        return {n: "(diff unavailable: " + res.stderr.strip().splitlines()[-1] + ")"
                for n in names}
    out: dict[str, str] = json.loads(res.stdout)
    return out


def _status(py: Path, d: Path, env: dict[str, str]) -> dict[str, str]:
    """mutant name -> mutmut's verdict (killed, survived, no tests, timeout, ...)."""
    out = subprocess.run([str(py), "-m", "mutmut", "results", "--all", "true"], cwd=d, env=env,
                         capture_output=True, text=True, check=False).stdout
    status: dict[str, str] = {}
    for line in out.splitlines():
        m = re.match(r"\s*(\S+):\s*(\w[\w ]*)$", line)
        if m:
            status[m.group(1)] = m.group(2).strip()
    return status


def _env() -> dict[str, str]:
    env = dict(os.environ, GAITDATA_SHARED_DATA=str(REPO.parent / "shared" / "data"),
               OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONHASHSEED="0")
    env.pop("PYTHONPATH", None)
    return env


def refresh_tests(group: str) -> Path:
    """Copy the worktree's current tests into the group's scratch copy (and its mutants/)."""
    d = WORK / group
    for dest in (d / "tests", d / "mutants" / "tests"):
        if dest.exists():
            shutil.rmtree(dest)
            shutil.copytree(REPO / "tests", dest,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return d


def run_group(py: Path, group: str, children: int, survivors_only: bool = False
              ) -> dict[str, object]:
    """mutmut over the group's module; ``survivors_only``: re-test only the mutants that
    survived the last run, against the current tests (after new tests were written)."""
    env = _env()
    t0 = time.time()
    if survivors_only:
        d = refresh_tests(group)
        names = sorted(k for k, v in _status(py, d, env).items() if v == "survived")
        cmd = ["nice", "-n", "10", str(py), "-m", "mutmut", "run", "--max-children",
               str(children), *names]
    else:
        d = prepare(group)
        cmd = ["nice", "-n", "10", str(py), "-m", "mutmut", "run", "--max-children",
               str(children), *ONLY.get(group, [])]
    log = d / "mutmut.log"
    with log.open("a" if survivors_only else "w") as fh:
        subprocess.run(cmd, cwd=d, env=env, stdout=fh, stderr=subprocess.STDOUT, check=False)
    status = _status(py, d, env)
    if group in ONLY:  # the group's scope only (the module's other mutants are not run)
        status = {k: v for k, v in status.items()
                  if any(fnmatch.fnmatch(k, pat) for pat in ONLY[group])}
    survivors = sorted(k for k, v in status.items() if v == "survived")
    killed = sum(v == "killed" for v in status.values())
    diffs = _diffs(py, d, env, survivors)
    counts: dict[str, int] = {}
    for v in status.values():
        counts[v] = counts.get(v, 0) + 1
    module = GROUPS[group][0] + (" (scope: see ONLY in run.py)" if group in ONLY else "")
    return {"module": module, "tests": GROUPS[group][1], "counts": counts,
            "killed": killed, "total": len(status), "survivors": diffs,
            "seconds": round(time.time() - t0)}


_EQUIVALENT = re.compile(  # a changed line differing only in one of these argument forms
    r"dtype=(np\.\w+|None|bool)|astype\((np\.\w+|None)|copy=(False|True|None)|"
    r"strict=(True|False|None)|, (np\.(float64|int64)|None|bool)(?=\))")
_RESHAPE = re.compile(r"reshape\(([^()]*?(?:\[[^\]]*\])?)(?:, )?[-+]?\d+\)")


def _norm(line: str) -> str:
    line = _RESHAPE.sub(lambda m: f"reshape({m.group(1)})", line)
    return _EQUIVALENT.sub("", line).replace(", )", ")").replace(",)", ")").replace(" ", "")


def presumed_equivalent(diff: str) -> bool:
    """A survivor whose every change is a dtype / copy / strict / reshape argument: the arrays
    there already have that dtype, the lengths are checked, -1 and -2 both mean "the rest"."""
    minus = [ln[1:] for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:] for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    if not minus or len(minus) != len(plus):
        return False
    return all(_norm(a) == _norm(b) for a, b in zip(minus, plus, strict=True))


def _row(r: dict[str, object]) -> str:
    counts: dict[str, int] = r["counts"]  # type: ignore[assignment]
    total, killed = int(r["total"]), int(r["killed"])  # type: ignore[call-overload]
    surv = counts.get("survived", 0)
    untested = total - killed - surv
    judged = killed + surv
    score = f"{100 * killed / judged:.1f} %" if judged else "n/a"
    overall = f"{100 * killed / total:.1f} %" if total else "n/a"
    diffs: dict[str, str] = r["survivors"]  # type: ignore[assignment]
    eq = sum(presumed_equivalent(x) for x in diffs.values())
    net = f"{100 * killed / (judged - eq):.1f} %" if judged - eq else "n/a"
    tests = ", ".join(f"`{t}`" for t in r["tests"] if str(t).startswith("tests/"))  # type: ignore[attr-defined]
    note = (f" (partial run: {counts.get('not checked', 0)} not checked, "
            f"{counts.get('timeout', 0)} timed out)" if r.get("partial") else "")
    return (f"| `{r['module']}`{note} | {tests} | {total} | {killed} | {surv} ({eq}) | "
            f"{untested} | {score} | {net} | {overall} |")


def _section(r: dict[str, object]) -> str:
    surv: dict[str, str] = r["survivors"]  # type: ignore[assignment]
    if not surv:
        return ""
    parts = [f"#### Survivors in `{r['module']}`\n"]
    for name, diff in surv.items():
        body = "\n".join(ln for ln in diff.splitlines()
                         if ln.startswith(("-", "+")) and not ln.startswith(("---", "+++")))
        fate = " — presumed equivalent (dtype / copy / strict argument)" if (
            presumed_equivalent(diff)) else ""
        parts.append(f"- `{name}`{fate}\n\n```diff\n{body}\n```\n")
    return "\n".join(parts) + "\n"


def _module_key(text: str) -> str:
    """The module path a table row or survivor heading names (before any ``(scope …)``)."""
    start = text.index("`") + 1
    return text[start : text.index("`", start)].split(" (")[0]


def parse_region(region: str) -> tuple[dict[str, str], dict[str, str]]:
    """The rows and survivor sections already in the doc's marked region, by module path."""
    rows: dict[str, str] = {}
    sections: dict[str, str] = {}
    for line in region.splitlines():
        if line.startswith("| `"):
            rows[_module_key(line)] = line
    chunks = region.split("#### Survivors in `")
    for chunk in chunks[1:]:
        text = "#### Survivors in `" + chunk
        sections[_module_key(text)] = text.rstrip("\n") + "\n\n"
    return rows, sections


HEADER = ("| module | tests | mutants | killed | survived (of which presumed equivalent) | "
          "no test runs it | score: killed / (killed + survived) | score without the presumed "
          "equivalents | killed / all |\n|---|---|---|---|---|---|---|---|---|")


def render(results: dict[str, dict[str, object]], previous: str = "") -> str:
    """The marked region: rows and survivors of ``results`` (groups in ``GROUPS`` order).

    A module with no result here keeps its row and survivors from ``previous`` (the doc's region),
    so one group's run on a fresh clone (no ``results.json``) leaves the other modules' rows.
    """
    old_rows, old_sections = parse_region(previous)
    new = {str(r["module"]).split(" (")[0]: r for r in results.values()}
    order = [GROUPS[g][0] for g in GROUPS]
    order += [m for m in list(old_rows) + list(new) if m not in order]
    rows, sections = [HEADER], []
    for m in dict.fromkeys(order):
        if m in new:
            rows.append(_row(new[m]))
            sections.append(_section(new[m]))
        elif m in old_rows:
            rows.append(old_rows[m])
            sections.append(old_sections.get(m, ""))
    return "\n".join(rows) + "\n\n" + "".join(sections).rstrip("\n") + "\n"


def main(argv: list[str]) -> int:
    survivors_only = "--survivors" in argv
    render_only = "--render" in argv
    argv = [a for a in argv if a not in ("--survivors", "--render")]
    groups = argv or list(GROUPS)
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        print(f"mutate: unknown group(s) {', '.join(unknown)}; groups: {', '.join(GROUPS)}")
        return 2
    py = ensure_env()
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    for g in [] if render_only else groups:
        print(f"mutate: {g} ({GROUPS[g][0]}) ...", flush=True)
        results[g] = run_group(py, g, int(os.environ.get("MUTATE_CHILDREN", "2")),
                               survivors_only and (WORK / g / "mutants").is_dir())
        r = results[g]
        print(f"mutate: {g}: {r['killed']}/{r['total']} killed, {len(r['survivors'])} survived "
              f"({r['seconds']} s)", flush=True)
        RESULTS.write_text(json.dumps(results, indent=1))
    text = DOC.read_text() if DOC.exists() else f"# Mutation testing\n\n{BEGIN}\n{END}\n"
    pre, _, rest = text.partition(BEGIN)
    region, _, post = rest.partition(END)
    ordered = {g: results[g] for g in GROUPS if g in results}
    DOC.write_text(f"{pre}{BEGIN}\n{render(ordered, region)}\n{END}{post}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
