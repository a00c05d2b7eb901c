"""Raw ROS messages as slices of one byte buffer: what the backends hand to the decoders.

A :class:`RawFrames` holds ``N`` serialised messages of one topic without one Python ``bytes``
object per message: the bytes they live in (a decompressed chunk, several chunks back to back, the
blobs of a sqlite range), and per message its byte offset and length in that buffer. Decoders
gather the values they need for all messages at once (:func:`gather`); the per-message fallback
materialises single messages on demand (:attr:`RawFrames.raws`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_BATCH_BYTES", "Batcher", "Locate", "RawFrames", "gather"]

Ints = NDArray[np.int64]

#: decompressed bytes held by one :class:`Batcher` before it hands its frames out (measured on the
#: 1M-message bench log: 4-16 MB read ~15 % faster than 64 MB, whose gathers miss the caches)
MAX_BATCH_BYTES = 16 << 20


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
    One fancy index over a view of ``dtype`` values starting at every byte (stride 1, unaligned),
    not per byte (2-3x faster than indexing ``itemsize``-byte rows of a window view).
    """
    dt = np.dtype(dtype)
    w = dt.itemsize
    if pos.size == 0:
        return np.zeros(0, dtype=dt.newbyteorder("="))
    if w == 1:
        return buf[pos].view(dt)
    if buf.flags.c_contiguous:
        every = np.ndarray(shape=(buf.shape[0] - w + 1,), dtype=dt, buffer=buf, strides=(1,))
        out = every[pos]
    else:
        win = np.lib.stride_tricks.as_strided(
            buf, shape=(buf.shape[0] - w + 1, w), strides=(1, 1)
        )
        out = win[pos].view(dt).reshape(-1)
    return out if dt.isnative else out.astype(dt.newbyteorder("="))


Locate = Callable[[NDArray[np.uint8], Ints, Ints, Ints, Ints], tuple[Ints, Ints, Ints]]


class Batcher:
    """Collects decompressed chunks and the index entries of the messages in them; hands out
    per-topic :class:`RawFrames` of at most ``size`` messages over one buffer (the chunks back to
    back) whenever a topic reaches ``size`` messages or the chunks :data:`MAX_BATCH_BYTES`.

    ``locate(buf, t, offsets, tags, ends)`` turns a topic's index entries (times, record offsets
    in ``buf``, a per-entry tag such as the connection id, the end of each entry's chunk in
    ``buf``) into ``(log times, message offsets, message lengths)``: once per batch and topic, not
    once per chunk.
    """

    def __init__(self, size: int, locate: Locate) -> None:
        self.size = size
        self.locate = locate
        self._bufs: list[NDArray[np.uint8]] = []
        self._parts: dict[str, list[tuple[int, Ints, Ints, Ints]]] = {}
        self._held: dict[str, int] = {}
        self._nbytes = 0

    def add(
        self, buf: NDArray[np.uint8], found: dict[str, tuple[Ints, Ints, Ints]]
    ) -> Iterator[tuple[str, RawFrames]]:
        """One chunk ``buf`` and per topic its index entries (times, record offsets, tags)."""
        k = len(self._bufs)
        self._bufs.append(buf)
        self._nbytes += buf.shape[0]
        for topic, (t, offs, tags) in found.items():
            self._parts.setdefault(topic, []).append((k, t, offs, tags))
            self._held[topic] = self._held.get(topic, 0) + offs.size
        if self._nbytes >= MAX_BATCH_BYTES or max(self._held.values(), default=0) >= self.size:
            yield from self.flush()

    def flush(self) -> Iterator[tuple[str, RawFrames]]:
        """Everything held, as frames (the held chunks are released)."""
        if not self._bufs:
            return
        lens = np.asarray([b.shape[0] for b in self._bufs], dtype=np.int64)
        ends = np.cumsum(lens)
        base = ends - lens
        buf = self._bufs[0] if len(self._bufs) == 1 else np.concatenate(self._bufs)
        parts = self._parts
        self._bufs, self._parts, self._held, self._nbytes = [], {}, {}, 0
        for topic, ps in parts.items():
            offs = np.concatenate([p[2] + base[p[0]] for p in ps])
            t, st, sz = self.locate(
                buf,
                np.concatenate([p[1] for p in ps]),
                offs,
                np.concatenate([p[3] for p in ps]),
                np.concatenate([np.full(p[2].size, ends[p[0]], dtype=np.int64) for p in ps]),
            )
            for k in range(0, t.size, self.size):
                sl = slice(k, k + self.size)
                yield topic, RawFrames(t[sl], buf, st[sl], sz[sl])
