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
_float_repr = float.__repr__  # what the json module writes for a finite float
_INF = float("inf")


def us(ns: int) -> str:
    """Integer ns as an exact decimal number of µs (JSON text)."""
    if type(ns) is not int:
        ns = int(ns)
    if ns >= 1000:  # the common case, by slicing the digits (one call per timestamp)
        s = int.__repr__(ns)
        head, tail = s[:-3], s[-3:]
        return head if tail == "000" else head + "." + tail
    if ns >= 0:
        return f"0.{ns:03d}" if ns else "0"
    q, r = divmod(-ns, 1000)
    return f"-{q}.{r:03d}" if r else f"-{q}"


def _args(args: Mapping[str, Any], keys: dict[str, str]) -> str:
    """``args`` as the JSON text the json module writes for it, built by hand for the plain
    values events carry (ints, finite floats, bools, None, strings; keys quoted once per
    writer in ``keys``); anything else goes to the json module itself, so the bytes are its
    own either way."""
    parts = []
    for k, v in args.items():
        kt = keys.get(k) if type(k) is str else None
        if kt is None:
            if type(k) is not str:
                return _dumps(args)
            kt = keys[k] = _dumps(k) + ":"
        tv = type(v)
        if tv is int:
            parts.append(kt + int.__repr__(v))
        elif tv is float and v - v == 0.0:  # finite (nan and inf go to the json module)
            parts.append(kt + _float_repr(v))
        elif v is True:
            parts.append(kt + "true")
        elif v is False:
            parts.append(kt + "false")
        elif v is None:
            parts.append(kt + "null")
        elif tv is str:
            parts.append(kt + _dumps(v))
        else:
            return _dumps(args)
    return "{" + ",".join(parts) + "}"


class TraceWriter:
    """Writes trace events to ``path`` as they come; :meth:`close` finishes the file.

    ``pid`` is fixed (one simulated device per file); tracks are threads named on creation.

    Speed: a run writes one event per task, so the constant head of each kind of event (its
    phase, name, pid and tid) is formatted once per track and name and kept; an event costs
    its times and args. The bytes are those the json module would write.
    """

    PID = 1

    def __init__(self, path: str | Path, *, process_name: str) -> None:
        self.path = Path(path)
        self._f: TextIO | None = open(
            self.path, "w", encoding="ascii", newline="\n", buffering=1 << 20
        )
        self._tracks: dict[str, int] = {}
        self._heads: dict[tuple[str, ...], str] = {}  # (kind, track or name[, name, cat])
        self._keys: dict[str, str] = {}  # args key -> its JSON text and colon
        self._f.write(
            '{"displayTimeUnit":"ms","traceEvents":[\n'
            f'{{"ph":"M","name":"process_name","pid":{self.PID},"tid":0,"args":{{"name":{_dumps(process_name)}}}}}'
        )
        self.n_events = 1

    # -- low level -----------------------------------------------------------------------
    def _raw(self, text: str) -> None:
        f = self._f
        assert f is not None, "trace already closed"
        f.write(",\n" + text)  # the process name is the first event: every later one follows one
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
        head = self._heads.get(("X", track, name, cat))
        if head is None:
            tid = self.track(track)
            head = self._heads[("X", track, name, cat)] = (
                f'{{"ph":"X","cat":"{cat}","name":{_dumps(name)},"pid":{self.PID},"tid":{tid},"ts":'
            )
        a = ',"args":' + _args(args, self._keys) + "}" if args else "}"
        self._raw(head + us(start_ns) + ',"dur":' + us(end_ns - start_ns) + a)

    def task_slice(
        self, track: str, name: str, start_ns: int, end_ns: int, frame: int, obj: int, n: int
    ) -> None:
        """:meth:`slice` of a task (category ``task``) with ``{"frame", "object",
        "gaussians"}`` args, for int ``frame``, ``obj`` and ``n``: the same bytes, less
        work (one per task of a run)."""
        head = self._heads.get(("X", track, name, "task"))
        if head is None:
            tid = self.track(track)
            head = self._heads[("X", track, name, "task")] = (
                f'{{"ph":"X","cat":"task","name":{_dumps(name)},"pid":{self.PID},"tid":{tid},"ts":'
            )
        self._raw(
            f'{head}{us(start_ns)},"dur":{us(end_ns - start_ns)},"args":{{"frame":{frame},'
            f'"object":{obj},"gaussians":{n}}}}}'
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
        head = self._heads.get(("C", name, ""))
        if head is None:
            head = self._heads[("C", name, "")] = (
                f'{{"ph":"C","name":{_dumps(name)},"pid":{self.PID},"ts":'
            )
        self._raw(head + us(ts_ns) + ',"args":' + _args(values, self._keys) + "}")

    def counter_int(self, name: str, ts_ns: int, key: str, value: int) -> None:
        """:meth:`counter` with one int series ``{key: value}``: the same bytes, less work
        (the lanes' queue depths, one sample per queue and instant)."""
        head = self._heads.get(("C1", name, key))
        if head is None:
            head = self._heads[("C1", name, key)] = (
                f'{{"ph":"C","name":{_dumps(name)},"pid":{self.PID},"ts":'
            )
            self._keys.setdefault(key, _dumps(key) + ":")
        self._raw(f'{head}{us(ts_ns)},"args":{{{self._keys[key]}{int.__repr__(value)}}}}}')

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
        n = self._heads.get(("s", name, ""))
        if n is None:
            n = self._heads[("s", name, "")] = _dumps(name)
        fid = int(flow_id)
        self._raw(
            f'{{"ph":"s","cat":"flow","name":{n},"id":{fid},"pid":{self.PID},'
            f'"tid":{s},"ts":{us(src_ns)}}},\n'
            f'{{"ph":"f","bp":"e","cat":"flow","name":{n},"id":{fid},'
            f'"pid":{self.PID},"tid":{d},"ts":{us(dst_ns)}}}'
        )
        self.n_events += 1  # two events in one write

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

    def task_slice(self, *a: Any) -> None:
        pass

    def counter(self, *a: Any, **k: Any) -> None:
        pass

    def counter_int(self, *a: Any) -> None:
        pass

    def flow(self, *a: Any, **k: Any) -> None:
        pass

    def close(self, metadata: Mapping[str, Any] | None = None) -> None:
        pass
