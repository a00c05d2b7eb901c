"""Run a C-extension file loader that can crash (scipy's MAT v5 reader, ezc3d) in a forked child.

scipy 1.17's ``loadmat`` and ezc3d segfault on some damaged files, and ezc3d allocates without
bound on others (gigabytes a second): in-process, ``gait ingest`` would die with the reader (no
one-line error, no exit 2) or eat the machine's memory. :func:`read_isolated` runs the loader in
a child made by :mod:`multiprocessing` with the ``fork`` start method (the child shares the
parent's imported modules: no re-import, a few milliseconds), under a memory cap and a time
limit. A child killed by a signal, exiting abnormally, running out of its memory cap or its time
becomes one :class:`~gaitdata.errors.SourceError` naming the file, what happened, what was
expected and what to do; an ordinary exception of the loader comes back as
:class:`ChildReadError` (its first line), which the reader words as it always did.

The result comes back **without pickle**: the child encodes it as a JSON header (the tree of
dicts, lists, tuples, strings, numbers; for every array its dtype, shape and order) plus the raw
bytes of each numeric array and ``bytes`` value, written to an anonymous memory file
(``memfd``, made before the fork); the parent maps it copy-on-write and rebuilds the arrays with
:func:`numpy.frombuffer` on it (no copy; object arrays and structs of objects element by
element, from the same tree). Only ``numpy.ndarray`` and scipy's MATLAB array classes
(``MatlabOpaque``, ``MatlabFunction``, ``MatlabObject``) are rebuilt; any other type in a
loader's result makes the child report "unsupported" and the parent read the file in-process.

In-process reading (no child) where fork is not available — not Linux, or inside a daemonic
:mod:`multiprocessing` worker (it may not have children) — or with ``GAITDATA_READ_IN_PROCESS=1``
in the environment; a crash there ends the process as before. Limits: the child's extra memory
is capped at ``GAITDATA_READER_MEMORY_MB`` (default: the larger of 4096 MB and 32 × the file's
size) above what the parent held at the fork (``RLIMIT_DATA``; a lower limit already set stays);
its time at ``GAITDATA_READER_TIMEOUT_S`` (default: 600 s + 1 s per MB of file).
"""

from __future__ import annotations

import json
import os
import signal
import struct
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.errors import SourceError

__all__ = [
    "IN_PROCESS_ENV",
    "MEMORY_ENV",
    "TIMEOUT_ENV",
    "ChildReadError",
    "array_classes",
    "decode_tree",
    "encode_tree",
    "isolation_available",
    "read_isolated",
]

IN_PROCESS_ENV = "GAITDATA_READ_IN_PROCESS"
MEMORY_ENV = "GAITDATA_READER_MEMORY_MB"
TIMEOUT_ENV = "GAITDATA_READER_TIMEOUT_S"
_ALIGN = 64  # every raw buffer starts on a 64-byte boundary of the received block


class ChildReadError(Exception):
    """The loader raised an ordinary exception (in the child): ``str`` is its first line, or its
    type name when it had no message; ``type_name`` the name of its type."""

    def __init__(self, message: str, type_name: str = "Exception") -> None:
        super().__init__(message)
        self.type_name = type_name


class _Unsupported(Exception):
    """A value in the loader's result that the codec does not carry (read in-process instead)."""


# --------------------------------------------------------------------------- codec (no pickle)
_SCIPY_CLASSES = ("MatlabOpaque", "MatlabFunction", "MatlabObject")


def array_classes() -> dict[str, type[Any]]:
    """The array classes the codec rebuilds, by name: ``ndarray`` and, once ``scipy.io`` is
    imported (never imported here: a C3D read does not need it), scipy's MATLAB classes."""
    classes: dict[str, type[Any]] = {"ndarray": np.ndarray}
    mat = sys.modules.get("scipy.io.matlab")
    for name in _SCIPY_CLASSES:
        if mat is not None and hasattr(mat, name):
            classes[name] = getattr(mat, name)
    return classes


def _class(name: str) -> type[Any]:
    if name in _SCIPY_CLASSES:
        import scipy.io.matlab  # noqa: F401  # the child decoded one: scipy is in use
    return array_classes()[name]


def _dtype_enc(dt: np.dtype[Any]) -> Any:
    if dt.subdtype is not None:
        base, shape = dt.subdtype
        return {"sub": _dtype_enc(base), "shape": list(shape)}
    if dt.names is not None:
        assert dt.fields is not None
        return {"names": list(dt.names), "formats": [_dtype_enc(dt.fields[n][0]) for n in dt.names],
                "offsets": [int(dt.fields[n][1]) for n in dt.names], "itemsize": dt.itemsize}
    return dt.str


def _dtype_dec(d: Any) -> np.dtype[Any]:
    if isinstance(d, str):
        return np.dtype(d)
    if "sub" in d:
        return np.dtype((_dtype_dec(d["sub"]), tuple(d["shape"])))
    return np.dtype({"names": d["names"], "formats": [_dtype_dec(f) for f in d["formats"]],
                     "offsets": d["offsets"], "itemsize": d["itemsize"]})


def encode_tree(obj: Any, bufs: list[memoryview], classes: dict[str, type[Any]]) -> Any:
    """One value as a JSON-able node; raw array bytes are appended to ``bufs`` (by index).

    Nodes: ``None``, ``["b"|"i"|"f"|"s", v]``, ``["y", buf]`` (bytes), ``["l"|"t", [nodes]]``,
    ``["d", [[key, value] ...]]`` (any Mapping), ``["g", dtype, buf]`` (a numpy scalar),
    ``["a", class, attrs, dtype, shape, fortran, buf]`` (an array without objects),
    ``["O", class, attrs, shape, [nodes]]`` (an object array, C order),
    ``["R", class, attrs, dtype, shape, [nodes per field]]`` (a structured array with objects).
    Raises ``_Unsupported`` for any other type.
    """
    if obj is None:
        return None
    if isinstance(obj, bool):
        return ["b", obj]
    if isinstance(obj, int):
        return ["i", obj]
    if isinstance(obj, float):
        return ["f", obj]
    if isinstance(obj, str):
        return ["s", obj]
    if isinstance(obj, bytes):
        bufs.append(memoryview(obj))
        return ["y", len(bufs) - 1]
    if isinstance(obj, list | tuple):
        return ["l" if isinstance(obj, list) else "t", [encode_tree(x, bufs, classes) for x in obj]]
    if isinstance(obj, Mapping):
        return ["d", [[encode_tree(k, bufs, classes), encode_tree(v, bufs, classes)]
                      for k, v in obj.items()]]
    if isinstance(obj, np.generic) and not obj.dtype.hasobject:
        bufs.append(np.ascontiguousarray(np.asarray(obj)).reshape(-1).view(np.uint8).data)
        return ["g", _dtype_enc(obj.dtype), len(bufs) - 1]
    if isinstance(obj, np.ndarray):
        name = type(obj).__name__
        if classes.get(name) is not type(obj):
            raise _Unsupported(f"array class {type(obj).__module__}.{name}")
        attrs = {"classname": obj.classname} if hasattr(obj, "classname") else {}
        arr = np.asarray(obj)
        shape = list(arr.shape)
        if not arr.dtype.hasobject:
            fortran = bool(arr.flags.f_contiguous and not arr.flags.c_contiguous)
            raw = np.asfortranarray(arr) if fortran else np.ascontiguousarray(arr)
            flat = raw.reshape(-1, order="F" if fortran else "C")
            bufs.append(flat.view(np.uint8).data if flat.size else memoryview(b""))
            return ["a", name, attrs, _dtype_enc(arr.dtype), shape, fortran, len(bufs) - 1]
        if arr.dtype.names is None:
            if arr.dtype.subdtype is not None:
                raise _Unsupported("object sub-array dtype")
            return ["O", name, attrs, shape, [encode_tree(x, bufs, classes)
                                              for x in arr.reshape(-1)]]
        return ["R", name, attrs, _dtype_enc(arr.dtype), shape,
                [encode_tree(np.asarray(arr[n]), bufs, classes) for n in arr.dtype.names]]
    raise _Unsupported(f"value of type {type(obj).__module__}.{type(obj).__name__}")


def decode_tree(node: Any, bufs: list[memoryview], classes: dict[str, type[Any]]) -> Any:
    """The value of a node made by :func:`encode_tree` (arrays view the received buffers)."""
    if node is None:
        return None
    tag = node[0]
    if tag in ("b", "i", "f", "s"):
        return node[1]
    if tag == "y":
        return bytes(bufs[node[1]])
    if tag in ("l", "t"):
        items = [decode_tree(x, bufs, classes) for x in node[1]]
        return items if tag == "l" else tuple(items)
    if tag == "d":
        return {decode_tree(k, bufs, classes): decode_tree(v, bufs, classes) for k, v in node[1]}
    if tag == "g":
        return _plain(_dtype_dec(node[1]), bufs[node[2]], [], False)[()]
    cls = classes[node[1]] if node[1] in classes else _class(node[1])
    attrs = node[2]
    if tag == "a":
        arr = _plain(_dtype_dec(node[3]), bufs[node[6]], node[4], node[5])
    elif tag == "O":
        arr = np.empty(tuple(node[3]), dtype=object)
        flat = arr.reshape(-1)
        for i, x in enumerate(node[4]):
            flat[i] = decode_tree(x, bufs, classes)
    elif tag == "R":
        dt = _dtype_dec(node[3])
        arr = np.empty(tuple(node[4]), dtype=dt)
        assert dt.names is not None
        for n, x in zip(dt.names, node[5], strict=True):
            arr[n] = decode_tree(x, bufs, classes)
    else:
        raise ValueError(f"unknown node tag {tag!r}")
    if cls is np.ndarray:
        return arr
    if "classname" in attrs:
        return cls(arr, attrs["classname"])
    return arr.view(cls)


def _plain(dt: np.dtype[Any], buf: memoryview, shape: list[int], fortran: bool) -> Any:
    if dt.hasobject:  # raw bytes never become object references
        raise ValueError("object dtype in a raw buffer")
    n = int(np.prod(shape, dtype=np.int64)) if shape else 1
    if n == 0:
        return np.empty(tuple(shape), dtype=dt, order="F" if fortran else "C")
    flat = np.frombuffer(buf, dtype=dt, count=n)
    return flat.reshape(tuple(shape), order="F" if fortran else "C")


# --------------------------------------------------------------------------- the child
def isolation_available() -> bool:
    """Whether :func:`read_isolated` forks (Linux with the ``fork`` start method, not inside a
    daemonic multiprocessing worker, ``GAITDATA_READ_IN_PROCESS`` not ``1``)."""
    import multiprocessing

    return (
        sys.platform.startswith("linux")
        and "fork" in multiprocessing.get_all_start_methods()
        and not multiprocessing.current_process().daemon
        and os.environ.get(IN_PROCESS_ENV) != "1"
    )


def _vm_data_bytes() -> int:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmData:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def _cap_memory(budget_bytes: int) -> None:
    import resource

    cap = _vm_data_bytes() + budget_bytes
    soft, hard = resource.getrlimit(resource.RLIMIT_DATA)
    if soft != resource.RLIM_INFINITY and soft < cap:
        return  # a lower cap already set (e.g. by a fuzzer) stays
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_DATA, (cap, hard))


def _send(fd: int, header: dict[str, Any], bufs: list[memoryview]) -> None:
    """The report into the (memory) file: 8-byte header length, JSON header, then each raw
    buffer at the next 64-byte boundary (one ``writev`` per 512 pieces); the length goes in
    last (0 until all is written)."""
    sizes = [b.nbytes for b in bufs]
    head = json.dumps({**header, "sizes": sizes}).encode()
    pieces: list[bytes | memoryview] = [bytes(8) + head + bytes(-(8 + len(head)) % _ALIGN)]
    pads = [bytes(k) for k in range(_ALIGN)]
    for b in bufs:
        pieces.append(b.cast("B") if b.nbytes else b)
        pieces.append(pads[-b.nbytes % _ALIGN])
    pieces = [x for x in pieces if len(x)]
    while pieces:
        chunk, pieces = pieces[:512], pieces[512:]
        done = os.writev(fd, chunk)
        total = sum(len(x) for x in chunk)
        if done < total:  # a short write: the rest of this chunk again, piece by piece
            rest = memoryview(b"".join(bytes(x) for x in chunk))[done:]
            while rest:
                rest = rest[os.write(fd, rest):]
    os.pwrite(fd, struct.pack("<Q", len(head)), 0)


def _child(fd: int, load: Callable[[], Any], budget_bytes: int) -> None:
    """In the forked child: cap memory, load, send the result or the failure, never raise."""
    import faulthandler
    import gc

    gc.disable()  # a collection would touch (copy-on-write) the whole inherited heap
    if faulthandler.is_enabled():  # the crash is reported by the parent, in one line
        faulthandler.disable()
    try:
        try:
            _cap_memory(budget_bytes)
            bufs: list[memoryview] = []
            tree = encode_tree(load(), bufs, array_classes())
            _send(fd, {"status": "ok", "tree": tree}, bufs)
        except MemoryError:
            _send(fd, {"status": "memory"}, [])
        except _Unsupported as err:
            _send(fd, {"status": "unsupported", "message": str(err)}, [])
        except Exception as err:
            text = str(err).strip()
            msg = text.splitlines()[0] if text else type(err).__name__
            status = "memory" if "bad_alloc" in text else "error"
            _send(fd, {"status": status, "message": msg, "type": type(err).__name__}, [])
    except BaseException:  # no room left for the report, an interrupt: the parent sees none
        os._exit(3)


def _receive(fd: int) -> tuple[dict[str, Any], list[memoryview]]:
    """The child's report from the memory file (mapped copy-on-write: writable arrays, no
    copy); ``({"status": "short"}, [])`` when it wrote none or an incomplete one."""
    import mmap

    size = os.fstat(fd).st_size
    if size < 8:
        return {"status": "short"}, []
    block = mmap.mmap(fd, size, flags=mmap.MAP_PRIVATE, prot=mmap.PROT_READ | mmap.PROT_WRITE)
    view = memoryview(block)
    (n,) = struct.unpack_from("<Q", view, 0)
    if n == 0 or 8 + n > size:
        return {"status": "short"}, []
    try:
        header: dict[str, Any] = json.loads(bytes(view[8 : 8 + n]))
    except ValueError:
        return {"status": "short"}, []
    at = 8 + n + (-(8 + n) % _ALIGN)
    bufs = []
    for s in (int(x) for x in header.get("sizes", [])):
        if at + s > size:
            return {"status": "short"}, []
        bufs.append(view[at : at + s])
        at += s + (-s % _ALIGN)
    return header, bufs


def _signal_name(sig: int) -> str:
    try:
        return signal.Signals(sig).name
    except ValueError:
        return "unknown"


def read_isolated(
    load: Callable[[], Any], path: Path, *, reader: str, expected: str, advice: str
) -> Any:
    """``load()`` run in a forked child (see the module docstring); its result, rebuilt.

    ``reader`` names the C extension in messages ("scipy's MAT v5 reader"), ``expected`` the
    file expected ("a readable MATLAB v5/v7.3 MAT-file"), ``advice`` what to do. Raises
    :class:`SourceError` when the child crashes, exits abnormally, runs out of its memory cap or
    its time; :class:`ChildReadError` when ``load`` raised an ordinary exception.
    """
    if not isolation_available():
        return load()
    import multiprocessing

    size = path.stat().st_size if path.is_file() else 0
    budget_mb = float(os.environ.get(MEMORY_ENV) or max(4096.0, 32 * size / 2**20))
    timeout_s = float(os.environ.get(TIMEOUT_ENV) or 600.0 + size / 2**20)
    where = f"{path}: {reader}"
    todo = f"expected {expected}; {advice}"
    fd = os.memfd_create("gaitdata-read", os.MFD_CLOEXEC)
    ctx = multiprocessing.get_context("fork")
    proc = ctx.Process(target=_child, args=(fd, load, int(budget_mb * 2**20)), daemon=True)
    import gc

    try:
        gc.freeze()  # the inherited objects: not scanned by the child's collector either
        try:
            proc.start()
        finally:
            gc.unfreeze()
        proc.join(timeout_s)
        if proc.is_alive():
            proc.kill()
            proc.join()
            raise SourceError(
                f"{where} did not finish within {timeout_s:g} s (stopped); {todo} "
                f"(or raise the limit: {TIMEOUT_ENV}=seconds)"
            )
        header, bufs = _receive(fd)
    finally:
        os.close(fd)
        if proc.is_alive():
            proc.kill()
            proc.join()
    code = proc.exitcode
    status = header.get("status")
    if status == "memory" or (code is not None and code < 0 and -code == signal.SIGKILL):
        raise SourceError(
            f"{where} ran out of memory (cap {budget_mb:.0f} MB for a {size}-byte file: a "
            f"damaged length field?); {todo} (or raise the cap: {MEMORY_ENV}=megabytes)"
        )
    if code is not None and code < 0:
        raise SourceError(
            f"{where} crashed (killed by signal {-code}, {_signal_name(-code)}) while reading "
            f"the file (damaged?); {todo}"
        )
    if status == "ok" and code == 0:
        return decode_tree(header["tree"], bufs, array_classes())
    if status == "error" and code == 0:
        raise ChildReadError(str(header.get("message", "")), str(header.get("type", "")))
    if status == "unsupported" and code == 0:
        return load()  # the child read the file without crashing: safe to repeat here
    raise SourceError(
        f"{where} exited abnormally (exit status {code}) while reading the file; {todo}"
    )
