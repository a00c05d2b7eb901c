"""Compile an exported C policy with the system compiler, and measure its footprint.

The flags are the issue's, ``cc -std=c99 -Wall -Wextra -Werror -pedantic -O2``, plus
``-ffp-contract=off``: no fused multiply-add contraction, so that the C rounds every product and
sum as the Python policy does (GCC's default in ISO C mode already, explicit here against
GNU-mode defaults and other compilers; with it the ADHDP actor is bit-identical to ``predict``).
``-fPIC -shared`` builds the library the loader calls through ctypes, ``-fstack-usage`` measures
the stack of the step function. Text and data sizes are read from the compiled object's ELF
section headers (the ``size`` tool's Berkeley columns: text = allocated read-only and executable
sections, data = writable, bss = no bits), so no binutils are needed.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import struct
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from gaitdata.errors import ConfigError

__all__ = ["CFLAGS", "Footprint", "compile_library", "compile_object", "elf_sizes", "footprint",
           "run_test_program"]

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2",
          "-ffp-contract=off")
"""The flags every export is compiled with: the issue's and no floating-point contraction."""


def _cc() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise ConfigError("gait export: no C compiler found (cc); install gcc or set CC")
    return cc


def _run(args: list[str], where: Path) -> None:
    try:
        out = subprocess.run(args, cwd=where, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as err:
        raise ConfigError(f"gait export: {args[0]} failed to run ({err})") from err
    if out.returncode != 0:
        first = (out.stderr or out.stdout).strip().splitlines()
        raise ConfigError(
            f"gait export: `{' '.join(args)}` in {where} failed: "
            f"{first[0] if first else 'exit ' + str(out.returncode)}"
        )


def compile_object(folder: Path, name: str, out_dir: Path, extra: tuple[str, ...] = ()) -> Path:
    """``NAME.c`` of ``folder`` compiled to ``out_dir/NAME.o`` (with ``-fstack-usage``)."""
    folder, out_dir = folder.resolve(), out_dir.resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    obj = out_dir / f"{name}.o"
    _run([_cc(), *CFLAGS, *extra, "-fstack-usage", "-c", str(folder / f"{name}.c"), "-o",
          str(obj)], out_dir)
    return obj


def _cache_dir(folder: Path) -> Path:
    cache = folder / ".build"
    try:
        cache.mkdir(exist_ok=True)
        probe = cache / ".probe"
        probe.write_text("", encoding="utf-8")
        probe.unlink()
        return cache
    except OSError:
        return Path(tempfile.gettempdir()) / "gaitdata-export-cache"


def compile_library(folder: Path, name: str) -> Path:
    """``NAME.c`` of ``folder`` as a shared library, cached by the source's hash in
    ``folder/.build`` (or the temporary directory when the folder is read-only)."""
    folder = folder.resolve()
    src = folder / f"{name}.c"
    hdr = folder / f"{name}.h"
    if not src.is_file() or not hdr.is_file():
        raise ConfigError(f"{folder}: {name}.c / {name}.h missing; re-run gait export")
    key = hashlib.sha256(src.read_bytes() + hdr.read_bytes()).hexdigest()[:16]
    cache = _cache_dir(folder)
    lib = cache / f"{name}-{key}.so"
    if lib.is_file():
        return lib
    cache.mkdir(parents=True, exist_ok=True)
    tmp = cache / f".{name}-{key}.{os.getpid()}.so"
    _run([_cc(), *CFLAGS, "-fPIC", "-shared", "-I", str(folder), str(src), "-o", str(tmp),
          "-lm"], folder)
    os.replace(tmp, lib)
    return lib


def run_test_program(folder: Path, name: str, tolerance: float) -> str:
    """Build ``NAME_test.c`` with ``NAME.c`` (the issue's flags) in a temporary directory and run
    it; its one output line. :class:`ConfigError` when it fails (error above ``tolerance``)."""
    folder = folder.resolve()
    with tempfile.TemporaryDirectory(prefix="gait-export-test-") as tmp:
        exe = Path(tmp) / f"{name}_test"
        _run([_cc(), *CFLAGS, "-I", str(folder), str(folder / f"{name}.c"),
              str(folder / f"{name}_test.c"), "-o", str(exe), "-lm"], Path(tmp))
        out = subprocess.run([str(exe), repr(tolerance)], capture_output=True, text=True,
                             timeout=60)
        line = out.stdout.strip()
        if out.returncode != 0:
            raise ConfigError(f"gait export: {name}_test: {line or 'exit ' + str(out.returncode)}"
                              f" (tolerance {tolerance:g})")
        return line


def elf_sizes(path: Path) -> tuple[int, int, int]:
    """``(text, data, bss)`` bytes of an ELF object, as ``size`` (Berkeley) counts them."""
    raw = path.read_bytes()
    if raw[:4] != b"\x7fELF":
        raise ConfigError(f"{path}: not an ELF object")
    is64 = raw[4] == 2
    end = "<" if raw[5] == 1 else ">"
    if is64:
        shoff = struct.unpack_from(end + "Q", raw, 0x28)[0]
        shentsize, shnum = struct.unpack_from(end + "HH", raw, 0x3A)
        fmt, flags_at, size_at = end + "IIQQQQ", 2, 5
    else:
        shoff = struct.unpack_from(end + "I", raw, 0x20)[0]
        shentsize, shnum = struct.unpack_from(end + "HH", raw, 0x2E)
        fmt, flags_at, size_at = end + "IIIIII", 2, 5
    text = data = bss = 0
    for i in range(shnum):
        fields = struct.unpack_from(fmt, raw, shoff + i * shentsize)
        sh_type, flags, size = fields[1], fields[flags_at], fields[size_at]
        if not flags & 0x2:  # SHF_ALLOC
            continue
        if sh_type == 8:  # SHT_NOBITS
            bss += size
        elif flags & 0x1:  # SHF_WRITE
            data += size
        else:
            text += size
    return text, data, bss


@dataclass(frozen=True)
class Footprint:
    """The compiled object's sizes (bytes) and the stack of ``NAME_step`` / ``NAME_predict``
    (bytes, from ``-fstack-usage``: the function's own frame plus those of the static functions
    it calls, which -O2 mostly inlines; ``None`` when the compiler did not report it)."""

    real: str
    text_bytes: int
    data_bytes: int
    bss_bytes: int
    stack_step_bytes: int | None
    stack_predict_bytes: int | None
    stack_note: str

    def to_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


def _stack(su: Path, name: str) -> tuple[dict[str, int], str]:
    out: dict[str, int] = {}
    qualifiers = []
    if su.is_file():
        for line in su.read_text(encoding="utf-8").splitlines():
            parts = line.split("\t")
            if len(parts) >= 3 and parts[1].strip().isdigit():
                fn = parts[0].rsplit(":", 1)[-1]
                out[fn] = int(parts[1])
                qualifiers.append(f"{fn}={parts[2].strip()}")
    return out, ", ".join(qualifiers)


def footprint(folder: Path, name: str, real: str) -> Footprint:
    """Compile ``NAME.c`` to an object (the issue's flags) and measure it."""
    with tempfile.TemporaryDirectory(prefix="gait-export-size-") as tmp:
        obj = compile_object(folder, name, Path(tmp))
        text, data, bss = elf_sizes(obj)
        frames, note = _stack(obj.with_suffix(".su"), name)
    callees = {"box_qp", "policy_core", "envelope", "responsibilities", "clampr"}
    own = sum(v for k, v in frames.items() if k in callees)
    step = frames.get(f"{name}_step")
    pred = frames.get(f"{name}_predict")
    return Footprint(
        real=real, text_bytes=text, data_bytes=data, bss_bytes=bss,
        stack_step_bytes=None if step is None else step + (pred or 0) + own,
        stack_predict_bytes=None if pred is None else pred + own,
        stack_note=("upper bound: the frames of the function, predict and every static helper "
                    f"not inlined, summed (-fstack-usage: {note})"),
    )
