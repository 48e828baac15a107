"""The simulated network: a bandwidth trace, a link that fetches GOV chunks, a player buffer.

Model (all times integer ns in the DES, rates in Mbit/s in the trace):

* **Bandwidth trace.** A CSV ``time_s,mbps``: each row's rate holds from its time until the
  next row's; the last row's rate holds for the median step between rows (a one-row trace
  is constant forever); then the trace repeats from its start, so a run may outlast it.
  A rate of 0 is a dead link for that stretch.
* **Link.** One HTTP request per GOV chunk, in GOV order, one at a time (no pipelining): a
  request costs one round trip (``rtt_ms``) before the first byte, then the chunk's bytes
  arrive at the trace's rate, integrated exactly over the trace's pieces
  (:meth:`BandwidthTrace.transfer_end_s`). A chunk counts as arrived when its last byte has.
* **Buffer.** The link requests the next chunk only while the buffer has room for it:
  ``buffered + chunk_duration <= buffer_s`` (an empty buffer always takes a chunk, so a GOV
  longer than the buffer cannot deadlock). ``buffered`` is the media time downloaded but not
  yet played: end of the last arrived GOV minus the playhead. The player tells the link when
  the playhead moves (:meth:`Link.playhead_moved`).
* **Start-up and stalls** belong to the player (:mod:`vegasim.player`): playback starts once
  ``startup_s`` of video has arrived, and a frame whose GOV has not arrived stalls playback
  (media time pauses) until it does.

A trace that never delivers a byte again (all zero) makes :meth:`transfer_end_s` return
``None``, and so does a transfer that would end past what simulated time can hold (2**53 ns,
a 1 bit/s trace and a megabyte chunk): the link stops, and the player's give-up bound
(``network.stall_allowance_s``) ends the run. :func:`give_up_message` says what happened in
one line: which trace, what it delivered, how long was simulated.

Trace files are checked where they are read: rates within 0 or
[:data:`~vegasim.limits.MIN_MBPS`, :data:`~vegasim.limits.MAX_MBPS`], times within
:data:`~vegasim.limits.MAX_TRACE_TIME_S`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import limits as L
from .core import Environment, Event
from .errors import UserError

NS = 1_000_000_000


@dataclass(frozen=True, eq=False)
class BandwidthTrace:
    """A piecewise-constant, periodic bandwidth: ``mbps[i]`` from ``times_s[i]`` to the next
    row, the whole pattern repeating every ``period_s`` seconds."""

    times_s: np.ndarray  # [R] float64, starts at 0, strictly increasing
    mbps: np.ndarray  # [R] float64, >= 0
    period_s: float
    name: str = ""

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, np.float64)
        r = np.asarray(self.mbps, np.float64)
        assert t.ndim == 1 and t.shape == r.shape and t.size > 0, "times_s and mbps: [R] each"
        assert t[0] == 0.0 and (np.diff(t) > 0).all(), "times_s must start at 0 and increase"
        assert (r >= 0).all() and np.isfinite(r).all(), "mbps must be finite and >= 0"
        assert self.period_s > t[-1], "period_s must exceed the last row's time"
        t.flags.writeable = False
        r.flags.writeable = False
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "mbps", r)

    # -- construction --------------------------------------------------------------------
    @staticmethod
    def constant(mbps: float) -> BandwidthTrace:
        """A link of constant rate."""
        return BandwidthTrace(np.zeros(1), np.array([float(mbps)]), 1.0, f"constant-{mbps:g}")

    @staticmethod
    def from_rows(rows: Sequence[tuple[float, float]], name: str = "") -> BandwidthTrace:
        """From ``(time_s, mbps)`` rows (see the module docstring for the last row's length)."""
        t = np.array([float(a) for a, _ in rows])
        r = np.array([float(b) for _, b in rows])
        step = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
        return BandwidthTrace(t, r, float(t[-1]) + step, name)

    @staticmethod
    def from_csv(path: str | Path) -> BandwidthTrace:
        """Read a ``time_s,mbps`` CSV; malformed content is a one-line :class:`UserError`
        naming the file and row."""
        path = Path(path)
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise UserError("bandwidth trace not found", where=str(path)) from None
        except IsADirectoryError:
            raise UserError("is a folder, expected a time_s,mbps CSV", where=str(path)) from None
        except UnicodeDecodeError:
            raise UserError("not a text file", where=str(path)) from None
        except OSError as e:
            raise UserError(f"cannot read ({e.strerror or e})", where=str(path)) from None
        reader = csv.reader(
            line for line in text.splitlines() if line.strip() and not line.startswith("#")
        )
        header = next(reader, None)
        if header is None or [h.strip() for h in header] != ["time_s", "mbps"]:
            raise UserError(
                f"expected the header 'time_s,mbps', got {','.join(header or [])!r}",
                where=str(path),
            )
        rows: list[tuple[float, float]] = []
        for i, row in enumerate(reader, start=2):
            where = f"{path}:{i}"
            if len(row) != 2:
                raise UserError(f"expected 2 columns, got {len(row)}", where=where)
            try:
                t, r = float(row[0]), float(row[1])
            except ValueError:
                raise UserError(f"not numbers: {','.join(row)!r}", where=where) from None
            if not (math.isfinite(t) and math.isfinite(r)) or r < 0 or t < 0:
                raise UserError("time_s and mbps must be finite numbers >= 0", where=where)
            if t > L.MAX_TRACE_TIME_S:
                raise UserError(f"time_s {t:g} is past {L.MAX_TRACE_TIME_S:g} s", where=where)
            if r > L.MAX_MBPS or 0 < r < L.MIN_MBPS:
                raise UserError(
                    f"mbps {r:g} is outside 0 or {L.MIN_MBPS:g}..{L.MAX_MBPS:g} (0 is a dead link)",
                    where=where,
                )
            if rows and t <= rows[-1][0]:
                raise UserError(
                    f"time_s must increase (got {t:g} after {rows[-1][0]:g})", where=where
                )
            if not rows and t != 0:
                raise UserError(f"the first row must be at time_s = 0 (got {t:g})", where=where)
            rows.append((t, r))
        if not rows:
            raise UserError("no rows", where=str(path))
        return BandwidthTrace.from_rows(rows, path.stem)

    # -- queries -------------------------------------------------------------------------
    @property
    def dead(self) -> bool:
        """True when the trace never delivers anything (every rate is 0)."""
        return not (self.mbps > 0).any()

    def mbps_at(self, t_s: float) -> float:
        """The rate at time ``t_s`` (seconds, repeated every period)."""
        u = t_s % self.period_s
        return float(self.mbps[np.searchsorted(self.times_s, u, side="right") - 1])

    def mean_mbps(self) -> float:
        """The time-average rate over one period."""
        ends = np.append(self.times_s[1:], self.period_s)
        return float(((ends - self.times_s) * self.mbps).sum() / self.period_s)

    def transfer_end_s(self, start_s: float, nbytes: float) -> float | None:
        """When ``nbytes`` started at ``start_s`` finish arriving (seconds), integrating the
        rate piece by piece; None if they never do (the trace is all zero)."""
        if nbytes <= 0:
            return start_s
        if self.dead:
            return None
        bits = float(nbytes) * 8.0
        per_period_bits = self.mean_mbps() * 1e6 * self.period_s
        ends = np.append(self.times_s[1:], self.period_s)
        k, t = divmod(start_s, self.period_s)
        base = k * self.period_s
        i = int(np.searchsorted(self.times_s, t, side="right") - 1)
        while True:
            rate = float(self.mbps[i]) * 1e6
            seg = float(ends[i]) - t
            if rate > 0 and rate * seg >= bits:
                return base + t + bits / rate
            bits -= rate * seg
            t = float(ends[i])
            i += 1
            if i == len(self.times_s):
                i, t = 0, 0.0
                base += self.period_s
                # Skip whole periods at once: a long transfer over a slow trace must not
                # cost a loop per piece. Keep at least one period's worth (or less) to go.
                n = math.floor(bits / per_period_bits)
                if n * per_period_bits >= bits:
                    n -= 1
                if n > 0:
                    bits -= n * per_period_bits
                    base += n * self.period_s


# States of the 5G-like generator: (name, median Mbps, log-normal spread).
_5G_STATES = (
    ("good", 700.0, 0.20),
    ("fair", 330.0, 0.25),
    ("poor", 120.0, 0.35),
    ("outage", 0.0, 0.0),
)
_5G_PROFILES = {
    # Per-step transition matrices (rows: from good, fair, poor, outage).
    "walk": (
        (0.90, 0.09, 0.01, 0.00),
        (0.15, 0.75, 0.10, 0.00),
        (0.05, 0.30, 0.64, 0.01),
        (0.0, 0.5, 0.5, 0.0),
    ),
    "drive": (
        (0.80, 0.15, 0.04, 0.01),
        (0.15, 0.62, 0.18, 0.05),
        (0.05, 0.25, 0.60, 0.10),
        (0.0, 0.3, 0.5, 0.2),
    ),
}


def synthetic_5g(
    kind: str, duration_s: float, *, step_s: float = 0.5, seed: int = 0
) -> BandwidthTrace:
    """A 5G-like bandwidth trace: a Markov chain over good (~700 Mbps), fair (~330), poor
    (~120) and outage (0) states, one step per ``step_s``, log-normal within a state.
    ``kind = "walk"`` (a pedestrian: mostly good, dips below Vega's 300 Mbps) or ``"drive"``
    (a car: more poor stretches and short handover outages). Seeded and deterministic;
    the shipped ``traces/bw-5g-*.csv`` were made with it."""
    trans = np.asarray(_5G_PROFILES[kind])
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5C]))
    n = int(math.ceil(duration_s / step_s))
    state, rows = 0, []
    for i in range(n):
        _, med, spread = _5G_STATES[state]
        rate = med * math.exp(spread * rng.standard_normal()) if med > 0 else 0.0
        rows.append((round(i * step_s, 6), round(rate, 1)))
        state = int(rng.choice(len(_5G_STATES), p=trans[state]))
    return BandwidthTrace.from_rows(rows, f"5g-{kind}")


@dataclass(frozen=True)
class Chunk:
    """One GOV as the network sees it: its bytes and the media interval it covers."""

    index: int
    nbytes: int
    media_start_ns: int
    media_end_ns: int
    name: str = ""


@dataclass(frozen=True)
class Arrival:
    """A chunk's download: when it was requested, when its first and last byte came."""

    index: int
    request_ns: int
    first_byte_ns: int
    end_ns: int
    nbytes: int


class Link:
    """The link process: downloads ``chunks`` in order into a bounded buffer.

    ``arrived[i]`` is an event that succeeds with the :class:`Arrival` of chunk ``i``.
    ``on_level(now_ns, buffered_ns)`` is called whenever the buffer level changes and
    ``on_arrival(arrival)`` when a chunk has arrived (for the trace).
    """

    def __init__(
        self,
        env: Environment,
        chunks: Sequence[Chunk],
        trace: BandwidthTrace,
        *,
        rtt_ms: float,
        buffer_s: float,
        on_level: Callable[[int, int], None] | None = None,
        on_arrival: Callable[[Arrival], None] | None = None,
    ) -> None:
        self.env = env
        self.chunks = list(chunks)
        self.trace = trace
        self.rtt_ns = int(round(rtt_ms * 1e6))
        self.buffer_ns = int(round(buffer_s * NS))
        self.arrived: list[Event] = [env.event() for _ in self.chunks]
        self.arrivals: list[Arrival] = []
        self.downloaded_media_ns = 0  # end of the last arrived chunk's media
        self.playhead_ns = 0
        self.bytes_done = 0
        self.on_level = on_level
        self.on_arrival = on_arrival
        self._room: Event | None = None
        self.stopped_at: int | None = None
        """The chunk the link gave up on: it would never arrive (see the module docstring)."""
        self.process = env.process(self._run(), name="link")

    @property
    def buffered_ns(self) -> int:
        """Media time downloaded and not yet played."""
        return max(0, self.downloaded_media_ns - self.playhead_ns)

    def playhead_moved(self, media_ns: int) -> None:
        """The player has played up to ``media_ns``: free the buffer behind it."""
        if media_ns > self.playhead_ns:
            self.playhead_ns = media_ns
            if self.on_level is not None:
                self.on_level(self.env.now, self.buffered_ns)
            if self._room is not None and not self._room.triggered:
                self._room.succeed()

    def _run(self) -> Generator:
        env = self.env
        for c in self.chunks:
            dur = c.media_end_ns - c.media_start_ns
            while self.buffered_ns > 0 and self.buffered_ns + dur > self.buffer_ns:
                self._room = env.event()
                yield self._room
            request = env.now
            yield env.timeout(self.rtt_ns)
            first = env.now
            end_s = self.trace.transfer_end_s(first / NS, c.nbytes)
            if end_s is None or end_s * NS >= L.MAX_SIM_NS:
                self.stopped_at = c.index
                return  # a dead link (or one too slow to finish in representable time)
            end = max(first, int(round(end_s * NS)))
            yield env.timeout(end - first)
            a = Arrival(c.index, request, first, end, c.nbytes)
            self.arrivals.append(a)
            self.bytes_done += c.nbytes
            self.downloaded_media_ns = c.media_end_ns
            if self.on_level is not None:
                self.on_level(env.now, self.buffered_ns)
            if self.on_arrival is not None:
                self.on_arrival(a)
            self.arrived[c.index].succeed(a)


def give_up_message(summary: dict, trace: str, allowance_s: float, rtt_ms: float = 0.0) -> str:
    """One line saying why playback gave up (``summary`` is a run's summary.json): which
    trace, what the link delivered, how much of the video was shown and how long was
    simulated, against the bound (the video's length plus ``network.stall_allowance_s``).
    A round trip longer than the whole simulation is named as the reason nothing came."""
    sim_s = float(summary.get("simulated_ms") or 0.0) / 1e3
    shown, total = summary.get("frames_shown", 0), summary.get("video_frames", 0)
    got = int(summary.get("bytes_downloaded") or 0)
    mean = float(summary.get("network_mean_mbps") or 0.0)
    if got == 0:
        link = f"the link delivered nothing (trace {trace}, mean {mean:g} Mbps)"
        if rtt_ms / 1e3 >= sim_s > 0:
            link += f": each request waits network.rtt_ms = {rtt_ms:g} ms first"
    else:
        link = f"the link delivered {L.human_bytes(got)} (trace {trace}, mean {mean:g} Mbps)"
    stalls = float(summary.get("stall_ms") or 0.0)
    if shown:
        played = f"{shown} frames shown ({summary.get('video_frames_shown', '?')} of {total} video frames), {stalls:.0f} ms of stalls"
    else:
        played = f"playback never started (0 of {total} video frames shown)"
    return (
        f"playback gave up after {sim_s:.1f} s simulated: {link}; {played} (the bound is the video's "
        f"length plus network.stall_allowance_s = {allowance_s:g} s)"
    )
