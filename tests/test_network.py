"""Network: bandwidth traces integrated exactly, the link's request/transfer timing against
hand-computed download times, the buffer's back-pressure, a dead link."""

from __future__ import annotations

import pytest

from vegasim.core import Environment
from vegasim.errors import UserError
from vegasim.limits import MAX_SIM_NS
from vegasim.network import NS, BandwidthTrace, Chunk, Link, give_up_message


def test_constant_rate_transfer_is_bytes_over_rate():
    tr = BandwidthTrace.constant(300)
    # 37.5 MB = 300 Mbit: one second at 300 Mbps.
    assert tr.transfer_end_s(0.0, 37_500_000) == pytest.approx(1.0, abs=1e-12)
    assert tr.transfer_end_s(2.5, 3_750_000) == pytest.approx(2.6, abs=1e-12)
    assert tr.transfer_end_s(1.0, 0) == 1.0


def test_piecewise_trace_integrates_across_pieces_and_periods():
    # 100 Mbps for 1 s, dead for 1 s, 200 Mbps for 1 s (the last row lasts the median step),
    # then again: 300 Mbit per 3 s period.
    tr = BandwidthTrace.from_rows([(0, 100), (1, 0), (2, 200)])
    assert tr.period_s == 3.0
    assert tr.mean_mbps() == pytest.approx(100.0)
    assert tr.transfer_end_s(0.0, 25_000_000) == pytest.approx(2.5)  # 100 Mbit + 100 at 200 Mbps
    assert tr.transfer_end_s(1.2, 12_500_000) == pytest.approx(2.5)  # waits out the dead second
    assert tr.transfer_end_s(0.0, 75_000_000) == pytest.approx(6.0)  # two whole periods
    # Ten periods and a bit: skipped whole, not piece by piece.
    assert tr.transfer_end_s(0.0, 10 * 37_500_000 + 6_250_000) == pytest.approx(30.5)
    assert tr.mbps_at(4.5) == 0.0 and tr.mbps_at(5.5) == 200.0


def test_dead_trace_never_delivers():
    tr = BandwidthTrace.from_rows([(0, 0)])
    assert tr.dead
    assert tr.transfer_end_s(0.0, 1) is None


@pytest.mark.parametrize(
    "text, msg",
    [
        ("time,mbps\n0,1\n", "header"),
        ("time_s,mbps\n1,5\n", "first row"),
        ("time_s,mbps\n0,5\n0,6\n", "increase"),
        ("time_s,mbps\n0,-1\n", ">= 0"),
        ("time_s,mbps\n0,abc\n", "not numbers"),
        ("time_s,mbps\n", "no rows"),
        (
            "time_s,mbps\n0,1e-9\n",
            "mbps 1e-09 is outside 0 or 1e-06",
        ),  # the trace: OverflowError in the DES
        ("time_s,mbps\n0,1e9\n", "mbps 1e.09 is outside"),
        ("time_s,mbps\n0,5\n1e7,5\n", "time_s 1e.07 is past"),
        ("time_s,mbps\n0,inf\n", "finite"),
    ],
)
def test_bad_trace_files_are_one_line_errors(tmp_path, text, msg):
    p = tmp_path / "bw.csv"
    p.write_text(text)
    with pytest.raises(UserError, match=msg) as e:
        BandwidthTrace.from_csv(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_missing_trace_names_the_file(tmp_path):
    with pytest.raises(UserError, match="bw-nope.csv"):
        BandwidthTrace.from_csv(tmp_path / "bw-nope.csv")


def _chunks(n, nbytes, dur_s=1.0):
    return [Chunk(i, nbytes, int(i * dur_s * NS), int((i + 1) * dur_s * NS)) for i in range(n)]


def test_link_downloads_in_order_with_one_rtt_per_request():
    env = Environment()
    link = Link(env, _chunks(3, 37_500_000), BandwidthTrace.constant(300), rtt_ms=20, buffer_s=100)
    env.run()
    got = [(a.request_ns, a.first_byte_ns, a.end_ns) for a in link.arrivals]
    # Each chunk: 20 ms round trip, then 1 s of transfer; the next request follows at once.
    assert got == [
        (0, 20_000_000, 1_020_000_000),
        (1_020_000_000, 1_040_000_000, 2_040_000_000),
        (2_040_000_000, 2_060_000_000, 3_060_000_000),
    ]
    assert link.bytes_done == 3 * 37_500_000


def test_full_buffer_holds_the_link_until_the_playhead_moves():
    env = Environment()
    link = Link(env, _chunks(3, 3_750_000), BandwidthTrace.constant(300), rtt_ms=0, buffer_s=1.5)

    def player():
        yield env.timeout(5 * NS)
        link.playhead_moved(int(0.6 * NS))  # 0.4 s left of chunk 1 in the buffer: room for one

    env.process(player())
    env.run()
    # Chunk 0 arrives at 0.1 s; chunk 1 would overfill (1 + 1 > 1.5): it waits until 5 s.
    # Then 1.4 s are buffered and chunk 2 waits for a playhead that never moves again.
    assert [a.request_ns for a in link.arrivals] == [0, 5 * NS]
    assert link.arrivals[1].end_ns == 5_100_000_000
    assert link.buffered_ns == int(1.4 * NS) and not link.arrived[2].triggered


def test_dead_link_stops_without_arrivals():
    env = Environment()
    link = Link(env, _chunks(2, 1000), BandwidthTrace.from_rows([(0, 0)]), rtt_ms=10, buffer_s=10)
    env.run()
    assert link.arrivals == [] and not link.arrived[0].triggered


def test_trace_that_is_a_folder_is_named(tmp_path):
    with pytest.raises(UserError, match="is a folder") as e:
        BandwidthTrace.from_csv(tmp_path)
    assert str(tmp_path) in str(e.value)


def test_a_link_too_slow_for_simulated_time_stops_instead_of_overflowing():
    """A 1e-9 Mbps link built in code (the CSV reader refuses it): a 1 MB chunk would take
    2.5e8 years; the link stops as a dead one does instead of raising OverflowError."""
    env = Environment()
    link = Link(env, _chunks(2, 1_000_000), BandwidthTrace.constant(1e-9), rtt_ms=10, buffer_s=10)
    env.run()
    assert link.arrivals == [] and link.stopped_at == 0 and env.now < MAX_SIM_NS


def test_give_up_message_says_what_the_link_delivered():
    s = {
        "simulated_ms": 30333.3,
        "frames_shown": 0,
        "video_frames": 10,
        "video_frames_shown": 0,
        "bytes_downloaded": 0,
        "network_mean_mbps": 0.0,
        "stall_ms": 0.0,
    }
    msg = give_up_message(s, "traces/bw-zero.csv", 30.0)
    assert (
        "after 30.3 s simulated" in msg
        and "the link delivered nothing (trace traces/bw-zero.csv" in msg
    )
    assert (
        "playback never started (0 of 10 video frames shown)" in msg
        and "stall_allowance_s = 30 s" in msg
    )
    assert "0 ms of stalls" not in msg and "\n" not in msg
    s.update(
        frames_shown=40,
        video_frames_shown=7,
        bytes_downloaded=2_500_000,
        network_mean_mbps=2.0,
        stall_ms=1500.0,
    )
    msg = give_up_message(s, "slow.csv", 30.0)
    assert (
        "delivered 2.50 MB (trace slow.csv, mean 2 Mbps)" in msg
        and "40 frames shown (7 of 10 video frames)" in msg
    )
    assert "1500 ms of stalls" in msg
