# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Per-message series of a bag run kept on disk, so that memory does not grow with the bag.

``scrpe bag`` reports statistics of every processed message (max, mean and 95th
percentile of both error magnitudes), plots them over time and, for a damaged bag,
looks at the bag times of every message read. A :class:`Spool` appends such columns
chunk by chunk to an unnamed temporary file and reads them back chunk by chunk; a
:class:`MessageSeries` is the stamps and magnitudes, with the statistics computed in
passes over the spool (the percentile exact, as :func:`numpy.percentile` gives it) and
a min/max envelope of bounded size for plots.
"""

import math
import tempfile
from typing import Dict, Iterator, Tuple

import numpy as np

#: Records read back at once.
READ_CHUNK = 1 << 16
#: Values gathered in memory to finish a percentile; the rest is counted, not kept.
SELECT_LIMIT = 1 << 16
#: Series up to this many messages are plotted point by point; longer ones by envelope.
PLOT_POINTS = 20000


class Spool:
    """Records of one NumPy dtype appended in chunks to a temporary file."""

    def __init__(self, dtype):
        self.dtype = np.dtype(dtype)
        self._file = None
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def append(self, records: np.ndarray) -> None:
        """Append ``records`` (converted to the spool's dtype)."""
        records = np.ascontiguousarray(records, dtype=self.dtype)
        if records.size == 0:
            return
        if self._file is None:
            self._file = tempfile.TemporaryFile(prefix='scrpe-series-')
        self._file.seek(0, 2)
        self._file.write(records.tobytes())
        self._count += records.size

    def __iter__(self) -> Iterator[np.ndarray]:
        """Yield the records in order, at most :data:`READ_CHUNK` at a time."""
        if self._file is None:
            return
        self._file.seek(0)
        left = self._count
        while left:
            n = min(left, READ_CHUNK)
            data = self._file.read(n * self.dtype.itemsize)
            yield np.frombuffer(data, dtype=self.dtype)
            left -= n

    def read_all(self) -> np.ndarray:
        """Return every record in one array (memory: the whole spool)."""
        parts = list(self)
        return np.concatenate(parts) if parts else np.zeros(0, dtype=self.dtype)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def kth_smallest(chunks, k: int, low: float, high: float) -> float:
    """
    Return the ``k``-th smallest (0-based) of the values that ``chunks()`` yields.

    ``low`` and ``high``: the smallest and the largest value. Each pass counts the
    values of the interval that holds the k-th into 1024 bins and keeps the bin that
    holds it, until few values (or a few representable numbers) are left: those are
    counted one by one. Memory: one chunk and :data:`SELECT_LIMIT` values.
    """
    below, closed = 0, True
    while low != high:
        def inside(x, low=low, high=high, closed=closed):
            return (x >= low) & ((x <= high) if closed else (x < high))
        narrow = high - low <= 4096 * np.spacing(max(abs(low), abs(high)))
        if narrow or sum(int(np.count_nonzero(inside(x))) for x in chunks()) \
                <= SELECT_LIMIT:
            counts: Dict[float, int] = {}
            for x in chunks():
                for value, n in zip(*np.unique(x[inside(x)], return_counts=True)):
                    counts[float(value)] = counts.get(float(value), 0) + int(n)
            values = sorted(counts)
            cumulative = below + np.cumsum([counts[v] for v in values])
            return values[int(np.searchsorted(cumulative, k, 'right'))]
        edges = np.linspace(low, high, 1025)
        counts_in = np.zeros(1024, dtype=np.int64)
        for x in chunks():
            bins = np.searchsorted(edges, x[inside(x)], 'right') - 1
            counts_in += np.bincount(np.clip(bins, 0, 1023), minlength=1024)
        cumulative = below + np.cumsum(counts_in)
        b = int(np.searchsorted(cumulative, k, 'right'))
        below = int(cumulative[b - 1]) if b else below
        closed = closed and b == 1023
        low, high = float(edges[b]), float(edges[b + 1])
    return low


def lerp(a: float, b: float, t: float) -> float:
    """Interpolate as numpy.percentile does (from the nearer end, t in [0, 1])."""
    diff = b - a
    return b - diff * (1 - t) if t >= 0.5 else a + diff * t


class MessageSeries:
    """Header stamps (ns) and error magnitudes (position m, orientation rad) per message."""

    RECORD = np.dtype([('stamp', '<i8'), ('magnitudes', '<f8', (2,))])

    def __init__(self):
        self._spool = Spool(self.RECORD)
        self._max = np.full(2, -math.inf)
        self._min = np.full(2, math.inf)
        self._sum = np.zeros(2)

    def __len__(self) -> int:
        return len(self._spool)

    def append(self, stamps_ns: np.ndarray, magnitudes: np.ndarray) -> None:
        """Append stamps (M,) and magnitudes (M, 2) of processed messages."""
        records = np.empty(len(stamps_ns), dtype=self.RECORD)
        records['stamp'] = stamps_ns
        records['magnitudes'] = magnitudes
        self._spool.append(records)
        if len(records):
            self._max = np.maximum(self._max, magnitudes.max(axis=0))
            self._min = np.minimum(self._min, magnitudes.min(axis=0))
            self._sum += magnitudes.sum(axis=0)

    @property
    def stamps_ns(self) -> np.ndarray:
        """Return every stamp, (M,) int64 (memory: the whole series)."""
        return self._spool.read_all()['stamp'].copy()

    @property
    def magnitudes(self) -> np.ndarray:
        """Return every magnitude pair, (M, 2) (memory: the whole series)."""
        return self._spool.read_all()['magnitudes'].copy()

    def column(self, k: int):
        """Return a function yielding magnitude column ``k`` chunk by chunk."""
        def chunks():
            for records in self._spool:
                yield records['magnitudes'][:, k]
        return chunks

    def statistics(self, scale: float = 1.0) -> Dict[int, Tuple[float, float, float]]:
        """{column: (max, mean, 95th percentile)} times ``scale``; NaN if empty."""
        n = len(self)
        out = {}
        for k in range(2):
            if n == 0:
                out[k] = (math.nan, math.nan, math.nan)
                continue
            # numpy.percentile's default ('linear'): between the order statistics
            # around rank 0.95 (n - 1).
            rank = 0.95 * (n - 1)
            lower = math.floor(rank)
            chunks = self.column(k)
            low, high = float(self._min[k]), float(self._max[k])
            a = kth_smallest(chunks, lower, low, high)
            b = kth_smallest(chunks, lower + 1, low, high) if lower + 1 < n else a
            p95 = lerp(a, b, rank - lower)
            out[k] = (high * scale, float(self._sum[k]) / n * scale, p95 * scale)
        return out

    def plot_points(self, points: int = PLOT_POINTS):
        """
        Return [(t s from the first stamp, values)] per magnitude column, for a plot.

        Up to ``points`` messages, every message; beyond, the smallest and the largest
        value of each of ``points / 2`` runs of consecutive messages, in time order
        (an envelope that draws as the full line does at any plot width).
        """
        n = len(self)
        if n <= points:
            records = self._spool.read_all()
            t = (records['stamp'] - records['stamp'][0]) * 1e-9 if n else np.zeros(0)
            return [(t, records['magnitudes'][:, k].copy()) for k in range(2)]
        runs = points // 2
        bounds = np.linspace(0, n, runs + 1).astype(np.int64)
        times = [[] for _ in range(2)]
        values = [[] for _ in range(2)]
        start, first = 0, None
        for records in self._spool:
            stop = start + len(records)
            if first is None:
                first = int(records['stamp'][0])
            # The runs that start inside this chunk (a run may span chunks: it is cut).
            edges = np.unique(np.clip(bounds, start, stop))
            for k in range(2):
                column = records['magnitudes'][:, k]
                for lo, hi in zip(edges[:-1], edges[1:]):
                    part = column[lo - start:hi - start]
                    ends = sorted({int(np.argmin(part)), int(np.argmax(part))})
                    for i in ends:
                        times[k].append(int(records['stamp'][lo - start + i]))
                        values[k].append(float(part[i]))
            start = stop
        return [((np.array(times[k], dtype=np.int64) - first) * 1e-9,
                 np.array(values[k])) for k in range(2)]

    def close(self) -> None:
        self._spool.close()
