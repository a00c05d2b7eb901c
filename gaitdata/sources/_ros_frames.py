"""Raw ROS messages as slices of one byte buffer: what the backends hand to the decoders.

A :class:`RawFrames` holds ``N`` serialised messages of one topic without one Python ``bytes``
object per message: the bytes they live in (a decompressed chunk, several chunks back to back, the
blobs of a sqlite range), and per message its byte offset and length in that buffer. Decoders
gather the values they need for all messages at once (:func:`gather`); the per-message fallback
materialises single messages on demand (:attr:`RawFrames.raws`).
"""

from __future__ import annotations

import contextlib
import queue
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar, overload

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_BATCH_BYTES", "Batcher", "RawFrames", "gather", "prefetch"]

T = TypeVar("T")
Ints = NDArray[np.int64]

#: decompressed bytes held by one :class:`Batcher` before it hands its frames out
MAX_BATCH_BYTES = 64 << 20


@dataclass
class RawFrames:
    """``N`` raw messages: log times (int64 ns, (N,)), the buffer (uint8, (B,)), byte offsets
    and lengths of each message in it (int64, (N,)). The buffer may hold other topics' too."""

    t_log_ns: NDArray[np.int64]
    buf: NDArray[np.uint8]
    start: NDArray[np.int64]
    size: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.start.shape[0])

    @classmethod
    def from_raws(
        cls, t_log_ns: Sequence[int] | NDArray[np.int64], raws: Sequence[bytes]
    ) -> RawFrames:
        """Frames over ``b"".join(raws)`` (one copy of the bytes)."""
        size = np.fromiter(map(len, raws), dtype=np.int64, count=len(raws))
        start = np.zeros(len(raws), dtype=np.int64)
        if len(raws) > 1:
            np.cumsum(size[:-1], out=start[1:])
        buf = np.frombuffer(b"".join(raws), dtype=np.uint8)
        return cls(np.asarray(t_log_ns, dtype=np.int64), buf, start, size)

    def take(self, rows: NDArray[np.intp]) -> RawFrames:
        """The messages ``rows`` (same buffer, no copy of the bytes)."""
        return RawFrames(self.t_log_ns[rows], self.buf, self.start[rows], self.size[rows])

    def raw(self, i: int) -> bytes:
        """Message ``i`` as bytes."""
        s = int(self.start[i])
        return self.buf[s : s + int(self.size[i])].tobytes()

    @property
    def raws(self) -> _LazyRaws:
        """The messages as a read-only sequence of ``bytes`` (each built when indexed)."""
        return _LazyRaws(self)


class _LazyRaws(Sequence[bytes]):
    def __init__(self, frames: RawFrames) -> None:
        self._f = frames

    def __len__(self) -> int:
        return len(self._f)

    @overload
    def __getitem__(self, i: int) -> bytes: ...
    @overload
    def __getitem__(self, i: slice) -> list[bytes]: ...
    def __getitem__(self, i: int | slice) -> bytes | list[bytes]:
        if isinstance(i, slice):
            return [self._f.raw(k) for k in range(len(self._f))[i]]
        if i < 0:
            i += len(self._f)
        if not 0 <= i < len(self._f):
            raise IndexError(i)
        return self._f.raw(i)

    def __iter__(self) -> Iterator[bytes]:
        for k in range(len(self._f)):
            yield self._f.raw(k)


def gather(
    buf: NDArray[np.uint8], pos: NDArray[np.int64], dtype: str | np.dtype[Any]
) -> NDArray[Any]:
    """Values of little-endian ``dtype`` at byte offsets ``pos`` (any alignment) of ``buf``.

    Shape (len(pos),), native byte order. ``pos`` must satisfy ``0 <= pos <= len(buf) - itemsize``.
    One fancy index over an overlapping-window view (``itemsize`` bytes per row), not per byte.
    """
    dt = np.dtype(dtype)
    w = dt.itemsize
    if pos.size == 0:
        return np.zeros(0, dtype=dt.newbyteorder("="))
    if w == 1:
        return buf[pos].view(dt)
    win = np.lib.stride_tricks.as_strided(buf, shape=(buf.shape[0] - w + 1, w), strides=(1, 1))
    out = win[pos].view(dt).reshape(-1)
    return out if dt.isnative else out.astype(dt.newbyteorder("="))


class Batcher:
    """Collects decompressed chunks and the messages located in them; hands out per-topic
    :class:`RawFrames` of at most ``size`` messages over one buffer (the chunks back to back),
    whenever a topic reaches ``size`` messages or the chunks :data:`MAX_BATCH_BYTES`."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._bufs: list[NDArray[np.uint8]] = []
        self._parts: dict[str, list[tuple[int, Ints, Ints, Ints]]] = {}
        self._held: dict[str, int] = {}
        self._nbytes = 0

    def add(
        self,
        buf: NDArray[np.uint8],
        found: dict[str, tuple[Ints, Ints, Ints]],
    ) -> Iterator[tuple[str, RawFrames]]:
        """One chunk ``buf`` and per topic its messages (log times, offsets in ``buf``, lengths)."""
        k = len(self._bufs)
        self._bufs.append(buf)
        self._nbytes += buf.shape[0]
        for topic, (t, st, sz) in found.items():
            self._parts.setdefault(topic, []).append((k, t, st, sz))
            self._held[topic] = self._held.get(topic, 0) + t.size
        if self._nbytes >= MAX_BATCH_BYTES or max(self._held.values(), default=0) >= self.size:
            yield from self.flush()

    def flush(self) -> Iterator[tuple[str, RawFrames]]:
        """Everything held, as frames (the held chunks are released)."""
        if not self._bufs:
            return
        base = np.cumsum([0] + [b.shape[0] for b in self._bufs[:-1]])
        buf = self._bufs[0] if len(self._bufs) == 1 else np.concatenate(self._bufs)
        parts = self._parts
        self._bufs, self._parts, self._held, self._nbytes = [], {}, {}, 0
        for topic, ps in parts.items():
            t = np.concatenate([p[1] for p in ps])
            st = np.concatenate([p[2] + base[p[0]] for p in ps])
            sz = np.concatenate([p[3] for p in ps])
            for k in range(0, t.size, self.size):
                sl = slice(k, k + self.size)
                yield topic, RawFrames(t[sl], buf, st[sl], sz[sl])


def prefetch(items: Iterator[T], depth: int = 2) -> Iterator[T]:
    """``items``, produced by a worker thread up to ``depth`` ahead of the consumer.

    Reading, decompressing (zstd, lz4, bz2) and sqlite queries release the GIL: the next batch is
    read while this one is decoded. The worker's exceptions are raised here; closing this
    generator early stops the worker (and closes ``items``) before it returns, so the caller may
    close the file right after.
    """
    q: queue.Queue[tuple[int, Any]] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(kind: int, value: Any) -> bool:
        while not stop.is_set():
            try:
                q.put((kind, value), timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for item in items:
                if not put(0, item):
                    break
            else:
                put(1, None)
        except BaseException as err:  # handed to the consumer, raised there
            put(2, err)
        finally:
            close = getattr(items, "close", None)
            if close is not None:
                close()

    worker = threading.Thread(target=work, name="gaitdata-prefetch", daemon=True)
    worker.start()
    try:
        while True:
            kind, value = q.get()
            if kind == 0:
                yield value
            elif kind == 2:
                raise value
            else:
                return
    finally:
        stop.set()
        while worker.is_alive():
            with contextlib.suppress(queue.Empty):
                q.get(timeout=0.05)
        worker.join()
