"""README code blocks run as tests (minari style): every ```python block, in order, one namespace.

Blocks run in a temporary working directory; the repository root is available as ``REPO`` so a block
can name the committed recipes (``REPO / "datasets" / ...``).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"```python\n(.*?)```", re.S)


def _blocks() -> list[str]:
    return BLOCK.findall((REPO / "README.md").read_text(encoding="utf-8"))


def test_readme_has_python_examples_that_check_themselves() -> None:
    blocks = _blocks()
    assert len(blocks) >= 1
    assert any("assert " in b for b in blocks), "README examples must state what they show"


def test_readme_python_blocks_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict[str, object] = {"REPO": REPO, "__name__": "__readme__"}
    for i, code in enumerate(_blocks()):
        try:
            exec(compile(code, f"README.md block {i + 1}", "exec"), namespace)
        except Exception as err:  # pragma: no cover - the failure message is the point
            raise AssertionError(f"README.md python block {i + 1} failed: {err!r}\n{code}") from err
