"""The documentation's code blocks run as tests (minari style): README.md and every docs/**/*.md.

* Every ```python block of a file runs, in order, in one namespace, in a temporary working
  directory; ``REPO`` (the repository root) is in the namespace so a block can name the committed
  recipes (``REPO / "datasets" / ...``).
* Every ```sh / ```bash / ```console block of a file runs as written with ``bash -euo pipefail``,
  the file's blocks in order in ONE shell session (state carries from block to block), in a fresh
  copy of the repository's tracked files (``git ls-files``) with ``shared`` beside it linked to the
  real ``../shared`` (so ``../shared/...`` resolves as on a fresh clone), and ``PATH`` starting
  with the directory of this interpreter (the venv's bin, where ``gait`` is). A line
  ``make TARGET`` is not run (those lines are the set-up commands that run this suite): the test
  checks that TARGET is a target of the Makefile. ``source .venv/bin/activate`` is checked to name
  the Makefile's venv and skipped.

A failure names the file, the block, the Markdown line and the command, with its output's tail.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```([A-Za-z0-9_+-]*)[^\n]*\n(.*?)^```[ \t]*$", re.M | re.S)
SHELL = {"sh", "bash", "console", "shell"}
MAKE_LINE = re.compile(r"^\s*make\s+([A-Za-z0-9_.-]+)\s*(?:#.*)?$")
ACTIVATE_LINE = re.compile(r"^\s*(?:source|\.)\s+(\S+/bin/activate)\s*(?:#.*)?$")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
TAIL_LINES = 60
SHELL_TIMEOUT_S = 900


@dataclass(frozen=True)
class Block:
    path: Path
    index: int  # 1-based, among the file's blocks of this kind
    line: int  # Markdown line of the block's first code line
    lang: str
    code: str

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(REPO)} {self.lang} block {self.index} (line {self.line})"


def doc_files() -> list[Path]:
    return [REPO / "README.md", *sorted((REPO / "docs").glob("**/*.md"))]


def blocks(path: Path, kinds: set[str]) -> list[Block]:
    text = path.read_text(encoding="utf-8")
    out: list[Block] = []
    for m in FENCE.finditer(text):
        lang = m.group(1).lower()
        if lang in kinds:
            line = text.count("\n", 0, m.start(2)) + 1
            out.append(Block(path, len(out) + 1, line, lang, m.group(2)))
    return out


def _ids(paths: list[Path]) -> list[str]:
    return [str(p.relative_to(REPO)) for p in paths]


def _tail(text: str, n: int = TAIL_LINES) -> str:
    lines = text.rstrip().splitlines()
    return "\n".join(lines[-n:])


def makefile_targets() -> set[str]:
    text = (REPO / "Makefile").read_text(encoding="utf-8")
    return set(re.findall(r"^([A-Za-z0-9_.-]+)\s*:(?!=)", text, re.M))


def makefile_venv() -> str:
    m = re.search(r"^VENV\s*:?=\s*(\S+)", (REPO / "Makefile").read_text(encoding="utf-8"), re.M)
    assert m, "the Makefile declares no VENV"
    return m.group(1)


PY_FILES = [p for p in doc_files() if blocks(p, {"python"})]
SH_FILES = [p for p in doc_files() if blocks(p, SHELL)]


# --- the shape of the documentation ------------------------------------------------------------


def test_readme_is_a_front_door() -> None:
    lines = (REPO / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250, f"README.md has {len(lines)} lines; at most 250 (details go to docs/)"
    py = blocks(REPO / "README.md", {"python"})
    assert py, "README.md has no python example"
    assert any("assert " in b.code for b in py), "README examples must state what they show"


def test_one_page_per_system() -> None:
    pages = {p.stem for p in (REPO / "docs" / "systems").glob("*.md")}
    assert {"knee-fsm", "ankle-aan", "hip-lift", "force-field", "transtibial"} <= pages
    assert (REPO / "bench" / "RESULTS.md").is_file()


@pytest.mark.parametrize("path", doc_files(), ids=_ids(doc_files()))
def test_relative_links_resolve(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    missing = [t for t in LINK.findall(text)
               if "://" not in t and not t.startswith("mailto:")
               and not (path.parent / t).resolve().exists()]
    assert not missing, f"{path.relative_to(REPO)} links to missing paths: {missing}"


# --- python blocks -----------------------------------------------------------------------------


@pytest.mark.parametrize("path", PY_FILES, ids=_ids(PY_FILES))
def test_python_blocks_run(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict[str, object] = {"REPO": REPO, "__name__": "__docs__"}
    for b in blocks(path, {"python"}):
        # pad so that tracebacks give the Markdown line numbers
        code = "\n" * (b.line - 1) + b.code
        try:
            exec(compile(code, str(b.path), "exec"), namespace)
        except Exception as err:  # the failure message is the point
            raise AssertionError(f"{b.where} failed: {err!r}\n{b.code}") from err


# --- shell blocks ------------------------------------------------------------------------------


def _fresh_copy(dest: Path) -> Path:
    """The repository's tracked files (as they are in the work tree) under ``dest/repo``, and
    ``dest/shared`` -> the real ``../shared``: what a fresh clone beside the shared folder sees."""
    out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True)
    root = dest / "repo"
    for name in out.stdout.decode().split("\0"):
        if not name:
            continue
        src = REPO / name
        if not src.exists() and not src.is_symlink():
            continue  # deleted in the work tree, not yet committed
        target = root / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            target.symlink_to(os.readlink(src))
        else:
            shutil.copy2(src, target)
    shared = REPO.parent / "shared"
    if shared.exists():
        (dest / "shared").symlink_to(shared, target_is_directory=True)
    return root


def _prepare(b: Block, targets: set[str], venv: str) -> str:
    """The block as bash runs it: ``make T`` lines checked and blanked, the venv activation
    checked and blanked; every other line as written (line numbers kept)."""
    lines = []
    for i, line in enumerate(b.code.splitlines()):
        where = f"{b.where}, line {b.line + i}: {line.strip()!r}"
        if m := MAKE_LINE.match(line):
            assert m.group(1) in targets, f"{where}: `{m.group(1)}` is no target of the Makefile"
            lines.append("")
        elif m := ACTIVATE_LINE.match(line):
            assert m.group(1) == f"{venv}/bin/activate", (
                f"{where}: the Makefile's venv is {venv}/, its activation {venv}/bin/activate")
            assert (Path(sys.prefix) / "bin" / "activate").is_file(), (
                f"{where}: the tests do not run in a venv (no {sys.prefix}/bin/activate)")
            lines.append("")
        else:
            lines.append(line)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("path", SH_FILES, ids=_ids(SH_FILES))
def test_shell_blocks_run(path: Path, tmp_path: Path) -> None:
    bs = blocks(path, SHELL)
    root = _fresh_copy(tmp_path)
    targets, venv = makefile_targets(), makefile_venv()
    scripts = tmp_path / "blocks"
    scripts.mkdir()
    driver = ["set -Eeuo pipefail",
              "trap 'echo \"::doc-failed:: ${BASH_SOURCE[0]##*/} ${LINENO} $?\" >&2' ERR"]
    for b in bs:
        f = scripts / f"block-{b.index}.sh"
        f.write_text(_prepare(b, targets, venv), encoding="utf-8")
        driver += [f"echo '::doc-block:: {b.index}' >&2", f"source {f}"]
    (scripts / "driver.sh").write_text("\n".join(driver) + "\n", encoding="utf-8")

    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["MPLBACKEND"] = "Agg"
    try:
        proc = subprocess.run(["bash", "-euo", "pipefail", str(scripts / "driver.sh")], cwd=root,
                              env=env, capture_output=True, text=True, timeout=SHELL_TIMEOUT_S)
    except subprocess.TimeoutExpired as err:
        out = (err.stdout or b"").decode() if isinstance(err.stdout, bytes) else (err.stdout or "")
        pytest.fail(f"{path.relative_to(REPO)}: shell blocks exceeded {SHELL_TIMEOUT_S} s\n"
                    f"{_tail(out)}")
    if proc.returncode == 0:
        return
    err = proc.stderr
    where = f"{path.relative_to(REPO)}: shell blocks failed (exit {proc.returncode})"
    started = re.findall(r"::doc-block:: (\d+)", err)
    failed = re.findall(r"::doc-failed:: block-(\d+)\.sh (\d+) (\d+)", err)
    if failed:
        index, lineno, _ = (int(v) for v in failed[-1])
    elif started:
        index, lineno = int(started[-1]), 0
    else:
        index, lineno = 0, 0
    if index:
        b = bs[index - 1]
        code = b.code.splitlines()
        shown = code[lineno - 1].strip() if 0 < lineno <= len(code) else "?"
        where = (f"{b.where} failed (exit {proc.returncode}) at Markdown line "
                 f"{b.line + max(lineno, 1) - 1}: {shown}")
    pytest.fail(f"{where}\n--- stdout (tail) ---\n{_tail(proc.stdout)}\n"
                f"--- stderr (tail) ---\n{_tail(err)}")
