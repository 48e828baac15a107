"""A streaming writer of Chrome Trace Event JSON, the format Perfetto and chrome://tracing read.

The file is ``{"displayTimeUnit": "ms", "traceEvents": [ ... ], "otherData": {...}}``, written
event by event as the run goes (memory stays flat however long the run), closed with the
metadata at the end. Times come in as integer simulated ns and are written in µs (the
format's unit) as exact decimals: ``1234567 ns -> 1234.567``. Nothing here reads a wall
clock, so the same run gives the same file byte for byte.

What a vegasim run puts in it (see :mod:`vegasim.player`): one named track (thread) per
processor lane, with one complete slice (``"ph": "X"``) per task carrying the frame, object
and Gaussian count in its args; a ``frames`` track with one slice per shown frame; a
``network`` track with one slice per chunk download; counters (``"ph": "C"``) for the
buffer level and the processors' queue depths; flow arrows (``"ph": "s"``/``"f"``) from
each hash to its MLP and from each object's last task into the frame's raster.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TextIO

_dumps = json.JSONEncoder(
    ensure_ascii=True, separators=(",", ":"), sort_keys=False, allow_nan=False
).encode


def us(ns: int) -> str:
    """Integer ns as an exact decimal number of µs (JSON text)."""
    ns = int(ns)
    sign = "-" if ns < 0 else ""
    q, r = divmod(abs(ns), 1000)
    return f"{sign}{q}.{r:03d}" if r else f"{sign}{q}"


class TraceWriter:
    """Writes trace events to ``path`` as they come; :meth:`close` finishes the file.

    ``pid`` is fixed (one simulated device per file); tracks are threads named on creation.
    """

    PID = 1

    def __init__(self, path: str | Path, *, process_name: str) -> None:
        self.path = Path(path)
        self._f: TextIO | None = open(
            self.path, "w", encoding="ascii", newline="\n", buffering=1 << 20
        )
        self._f.write('{"displayTimeUnit":"ms","traceEvents":[\n')
        self._first = True
        self._tracks: dict[str, int] = {}
        self.n_events = 0
        self._raw(
            f'{{"ph":"M","name":"process_name","pid":{self.PID},"tid":0,"args":{{"name":{_dumps(process_name)}}}}}'
        )

    # -- low level -----------------------------------------------------------------------
    def _raw(self, text: str) -> None:
        f = self._f
        assert f is not None, "trace already closed"
        if self._first:
            self._first = False
        else:
            f.write(",\n")
        f.write(text)
        self.n_events += 1

    def track(self, name: str) -> int:
        """The thread id of track ``name`` (created, named and ordered on first use)."""
        tid = self._tracks.get(name)
        if tid is None:
            tid = self._tracks[name] = len(self._tracks) + 1
            self._raw(
                f'{{"ph":"M","name":"thread_name","pid":{self.PID},"tid":{tid},"args":{{"name":{_dumps(name)}}}}}'
            )
            self._raw(
                f'{{"ph":"M","name":"thread_sort_index","pid":{self.PID},"tid":{tid},"args":{{"sort_index":{tid}}}}}'
            )
        return tid

    # -- events --------------------------------------------------------------------------
    def slice(
        self,
        track: str,
        name: str,
        start_ns: int,
        end_ns: int,
        args: Mapping[str, Any] | None = None,
        cat: str = "task",
    ) -> None:
        """A complete slice on ``track`` from ``start_ns`` to ``end_ns``."""
        tid = self.track(track)
        a = f',"args":{_dumps(args)}' if args else ""
        self._raw(
            f'{{"ph":"X","cat":"{cat}","name":{_dumps(name)},"pid":{self.PID},"tid":{tid},'
            f'"ts":{us(start_ns)},"dur":{us(end_ns - start_ns)}{a}}}'
        )

    def instant(
        self, track: str, name: str, ts_ns: int, args: Mapping[str, Any] | None = None
    ) -> None:
        """An instant event (a thread-scoped marker)."""
        tid = self.track(track)
        a = f',"args":{_dumps(args)}' if args else ""
        self._raw(
            f'{{"ph":"i","s":"t","name":{_dumps(name)},"pid":{self.PID},"tid":{tid},"ts":{us(ts_ns)}{a}}}'
        )

    def counter(self, name: str, ts_ns: int, values: Mapping[str, float]) -> None:
        """A counter sample: a counter track ``name`` with one series per key."""
        self._raw(
            f'{{"ph":"C","name":{_dumps(name)},"pid":{self.PID},"ts":{us(ts_ns)},"args":{_dumps(values)}}}'
        )

    def flow(
        self,
        flow_id: int,
        src_track: str,
        src_ns: int,
        dst_track: str,
        dst_ns: int,
        name: str = "dependency",
    ) -> None:
        """An arrow from the slice enclosing ``src_ns`` on ``src_track`` to the slice that
        encloses ``dst_ns`` on ``dst_track`` (bound to the enclosing slice: ``"bp": "e"``)."""
        s, d = self.track(src_track), self.track(dst_track)
        self._raw(
            f'{{"ph":"s","cat":"flow","name":{_dumps(name)},"id":{int(flow_id)},"pid":{self.PID},'
            f'"tid":{s},"ts":{us(src_ns)}}}'
        )
        self._raw(
            f'{{"ph":"f","bp":"e","cat":"flow","name":{_dumps(name)},"id":{int(flow_id)},'
            f'"pid":{self.PID},"tid":{d},"ts":{us(dst_ns)}}}'
        )

    def close(self, metadata: Mapping[str, Any] | None = None) -> None:
        """Finish the file (``otherData`` carries ``metadata``); safe to call twice."""
        if self._f is None:
            return
        self._f.write("\n]")
        if metadata:
            self._f.write(f',"otherData":{_dumps(dict(metadata))}')
        self._f.write("}\n")
        self._f.close()
        self._f = None

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class NullTrace:
    """The trace writer's interface doing nothing (``output.trace = false``)."""

    n_events = 0

    def track(self, name: str) -> int:
        return 0

    def slice(self, *a: Any, **k: Any) -> None:
        pass

    def instant(self, *a: Any, **k: Any) -> None:
        pass

    def counter(self, *a: Any, **k: Any) -> None:
        pass

    def flow(self, *a: Any, **k: Any) -> None:
        pass

    def close(self, metadata: Mapping[str, Any] | None = None) -> None:
        pass
