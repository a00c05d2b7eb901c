"""The workers' preload: which modules an ingest's tasks import, imported in a thread."""

from __future__ import annotations

import sys
import threading
from pathlib import Path

from gaitdata.pipeline.cluster import _preload, _preload_modules


def test_the_readers_of_the_sources_formats_then_the_pipeline_and_writer(tmp_path: Path) -> None:
    for name in ("a.mcap", "b.bag", "c.csv", "d.unknown"):
        (tmp_path / name).write_bytes(b"")
    (tmp_path / "bag_folder").mkdir()
    paths = [str(tmp_path / n) for n in ("a.mcap", "b.bag", "c.csv", "d.unknown", "bag_folder")]
    assert _preload_modules(paths) == [
        "gaitdata.sources.ros", "gaitdata.sources.table",  # one each; the unknown suffix: none
        "gaitdata.pipeline.files", "gaitdata.lerobot.writer",
    ]


def test_preload_imports_in_a_thread_and_skips_what_fails(tmp_path: Path) -> None:
    name = "gaitdata_preload_probe_module"
    assert name not in sys.modules
    src = tmp_path / f"{name}.py"
    src.write_text("VALUE = 1\n", encoding="utf-8")
    sys.path.insert(0, str(src.parent))
    try:
        assert _preload(["no_such_module_for_gaitdata", name]) is True
        for t in threading.enumerate():
            if t.name == "gaitdata-preload":
                t.join(10)
        assert sys.modules[name].VALUE == 1
    finally:
        sys.path.remove(str(src.parent))
        sys.modules.pop(name, None)
