"""The cache: a damaged entry (stream, ground truth, layout) is discarded with one warning and
rebuilt, never copied out as good nor failing every later run; concurrent writers of one
entry never collide and the first complete stream wins."""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
import pytest
from test_container import _write, edit_manifest

from vegasim import cache
from vegasim.codec import container as C


# -- streams: encode_scenario's cache hits are verified -------------------------------------------
@pytest.fixture
def fake_encoder(monkeypatch, tmp_path):
    """A private cache and an encoder that writes a small synthetic stream as the cache entry
    (so a rebuild costs milliseconds); returns the list of entries it encoded."""
    from vegasim.codec import encoder

    monkeypatch.setenv("VEGASIM_CACHE", str(tmp_path / "cache"))
    calls: list[Path] = []

    def fake(scenario, scene, codec, key, path, progress, key_frames):
        from vegasim.codec.stream import summarise

        calls.append(path)
        _write(path.parent, name=path.name, force=True, summary={"cache_key": key})
        quality = {
            "encoder_psnr_mean": 40.0,
            "encoder_psnr_min": 39.0,
            "encoder_ssim_mean": 0.99,
            "encoder_ssim_min": 0.98,
            "quality_cameras": 1,
        }
        full = {**summarise(C.StreamReader(path).manifest), **quality, "cache_key": key}
        edit_manifest(path, lambda d: d.update(summary=full))  # what the encoder writes last
        return C.StreamReader(path).manifest, []

    monkeypatch.setattr(encoder, "_encode", fake)
    return calls


@pytest.fixture
def scen(tmp_path):
    from test_encoder import write_tiny_scenario

    return write_tiny_scenario(tmp_path / "scen")


def _flip(path: Path, at: int | None = None) -> None:
    b = bytearray(path.read_bytes())
    b[len(b) // 2 if at is None else at] ^= 0x10
    path.write_bytes(bytes(b))


def _damage_warnings(caplog) -> list[str]:
    return [
        r.getMessage()
        for r in caplog.records
        if r.levelno == logging.WARNING and "discarding a damaged cache entry" in r.getMessage()
    ]


def test_a_corrupt_cached_chunk_is_rebuilt_not_copied(cli, fake_encoder, scen, tmp_path, caplog):
    """Reproduction 3: one flipped byte in a cached chunk, then `encode --out X` said "(cached:
    nothing encoded)", exited 0 and copied the corrupt stream; later runs stopped on it."""
    code, out, err = cli("encode", scen, "--no-progress")
    assert code == 0 and len(fake_encoder) == 1, err
    entry = fake_encoder[0]
    _flip(entry / "gov_0001.safetensors")
    caplog.clear()
    code, out, err = cli("encode", scen, "--out", tmp_path / "x", "--no-progress")
    assert code == 0, err
    assert "cached: nothing encoded" not in out and len(fake_encoder) == 2  # rebuilt
    warned = _damage_warnings(caplog)
    assert len(warned) == 1 and "gov_0001.safetensors: checksum mismatch" in warned[0]
    assert C.StreamReader(tmp_path / "x").verify() == []  # the copy is the rebuilt, intact stream
    assert C.StreamReader(entry).verify() == []
    code, out, err = cli("encode", scen, "--no-progress")  # and later runs hit the cache again
    assert code == 0 and "cached: nothing encoded" in out and len(fake_encoder) == 2


@pytest.mark.parametrize(
    "damage",
    [
        "manifest edited",
        "manifest truncated",
        "digest deleted",
        "chunk missing",
        "chunk truncated",
        "manifest a directory",
    ],
)
def test_any_damaged_cache_entry_is_rebuilt(fake_encoder, scen, caplog, damage):
    from vegasim.codec.encoder import encode_scenario
    from vegasim.scenario import load_scenario

    sc = load_scenario(scen)
    entry = encode_scenario(sc, progress=False).path
    if damage == "manifest edited":
        edit_manifest(entry, lambda d: d["objects"][0].update(n_gaussians=6), redigest=False)
    elif damage == "manifest truncated":
        (entry / C.MANIFEST).write_bytes((entry / C.MANIFEST).read_bytes()[:200])
    elif damage == "digest deleted":
        (entry / C.DIGEST).unlink()
    elif damage == "chunk missing":
        (entry / "gov_0000.safetensors").unlink()
    elif damage == "chunk truncated":
        p = entry / "gov_0000.safetensors"
        p.write_bytes(p.read_bytes()[:-1])
    else:
        (entry / C.MANIFEST).unlink()
        (entry / C.MANIFEST).mkdir()
    caplog.clear()
    r = encode_scenario(sc, progress=False)
    assert not r.cached and len(fake_encoder) == 2 and len(_damage_warnings(caplog)) == 1
    assert C.StreamReader(r.path).verify() == []
    assert encode_scenario(sc, progress=False).cached and len(fake_encoder) == 2


def test_an_intact_cache_hit_costs_no_rebuild_and_no_warning(fake_encoder, scen, caplog):
    from vegasim.codec.encoder import encode_scenario
    from vegasim.scenario import load_scenario

    sc = load_scenario(scen)
    encode_scenario(sc, progress=False)
    caplog.clear()
    assert encode_scenario(sc, progress=False).cached and len(fake_encoder) == 1
    assert _damage_warnings(caplog) == []


# -- concurrent stream writers ------------------------------------------------------------------
def test_a_stream_that_appears_while_writing_wins(tmp_path):
    """A forced writer replaces the stream that was there when it started, not one that a
    concurrent writer committed meanwhile (whose readers must not see it change)."""
    target = tmp_path / "s.vega"
    _write(tmp_path, codec="base")  # the old entry
    old = os.lstat(target).st_ino
    slow = C.StreamWriter(target, force=True)
    (slow.tmp / "marker").write_text("slow")
    _write(tmp_path, force=True)  # a concurrent writer replaces the old entry first
    winner = os.lstat(target).st_ino
    assert winner != old
    for f in ("manifest.json", "manifest.sha256"):  # slow's stream, finished
        (slow.tmp / f).write_bytes((target / f).read_bytes())
    assert slow.commit() == target
    assert os.lstat(target).st_ino == winner and not (target / "marker").exists()
    assert not slow.tmp.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["s.vega"]


def _write_same_stream(folder: str, barrier, codec: str) -> None:
    """A worker: build the same stream as the others and commit at the same moment."""
    import test_container

    real = C.StreamWriter.commit

    def commit(self):
        barrier.wait(timeout=60)
        return real(self)

    C.StreamWriter.commit = commit
    test_container._write(Path(folder), codec=codec, force=True)


def test_two_processes_writing_one_stream(tmp_path):
    ctx = mp.get_context("spawn")
    barrier = ctx.Barrier(2)
    procs = [
        ctx.Process(target=_write_same_stream, args=(str(tmp_path), barrier, "base"))
        for _ in range(2)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    assert C.StreamReader(tmp_path / "s.vega").verify() == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.vega"]  # no temporary left


# -- file entries: ground truth and layouts --------------------------------------------------------
def _write_many(path: str, barrier, n: int) -> None:
    """A worker: write one entry ``n`` times and read it back in between."""
    barrier.wait(timeout=60)
    for i in range(n):
        a = np.full(1000, i % 7, np.int16)
        cache.write_atomic(Path(path), lambda f, a=a: np.savez(f, a=a))
        with np.load(path) as z:
            assert z["a"].shape == (1000,)


def test_concurrent_writers_of_one_file_entry_never_collide(tmp_path):
    """Reproduction 3: two runs on one cache, one died with FileNotFoundError on the ground
    truth's temporary name (``*.npz.tmp.npz``, the same in every process)."""
    ctx = mp.get_context("spawn")
    barrier = ctx.Barrier(2)
    path = tmp_path / "00000-abc.npz"
    procs = [ctx.Process(target=_write_many, args=(str(path), barrier, 100)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


class TinyScene:
    """A scene source for the ground truth: five blobs, every frame the same."""

    def __init__(self) -> None:
        from test_encoder import blobs

        self.g = blobs(20)

    def content_hash(self) -> str:
        return "tiny-test-scene"

    def frame(self, v: int):
        return self.g


def _camera():
    from vegasim.camera import Camera

    return Camera.look_at((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), width=32, height=18)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "wrong size", "empty"])
def test_a_damaged_ground_truth_entry_is_rebuilt(tmp_path, monkeypatch, caplog, damage):
    """Reproduction 3: a damaged ground-truth .npz raised BadZipFile on every run."""
    from vegasim.playback.groundtruth import GroundTruth

    monkeypatch.setenv("VEGASIM_CACHE", str(tmp_path / "cache"))
    cam = _camera()
    img, omap = GroundTruth(TinyScene(), (0, 0, 0)).get(0, cam)
    assert img.max() > 0.1  # the blobs are in view
    (entry,) = (tmp_path / "cache" / "groundtruth").glob("*/*.npz")
    if damage == "truncated":
        entry.write_bytes(entry.read_bytes()[:60])
    elif damage == "garbage":
        entry.write_bytes(os.urandom(500))
    elif damage == "empty":
        entry.write_bytes(b"")
    else:
        np.savez(entry, image=np.zeros((2, 2, 3), np.uint16), object_map=np.zeros((2, 2), np.int16))
    caplog.clear()
    gt = GroundTruth(TinyScene(), (0, 0, 0))
    img2, omap2 = gt.get(0, cam)
    assert gt.misses == 1 and len(_damage_warnings(caplog)) == 1
    np.testing.assert_array_equal(img2, img)
    np.testing.assert_array_equal(omap2, omap)
    gt3 = GroundTruth(TinyScene(), (0, 0, 0))  # rebuilt: the next run hits it
    np.testing.assert_array_equal(gt3.get(0, cam)[0], img)
    assert gt3.hits == 1


def test_object_ids_beyond_int16_survive_the_ground_truth_cache(tmp_path, monkeypatch):
    from vegasim.gaussians import Gaussians
    from vegasim.playback.groundtruth import GroundTruth

    monkeypatch.setenv("VEGASIM_CACHE", str(tmp_path / "cache"))
    scene = TinyScene()
    g = scene.g
    scene.g = Gaussians(g.means, g.quats, g.scales, g.opacities, g.sh, g.object_ids + 40_000)
    cam = _camera()
    _, omap = GroundTruth(scene, (0, 0, 0)).get(0, cam)
    gt = GroundTruth(scene, (0, 0, 0))
    _, again = gt.get(0, cam)
    assert gt.hits == 1 and omap.max() >= 40_000
    np.testing.assert_array_equal(again, omap)


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    dead = tmp_path / ".00001-x.npz.tmp-999999999-deadbeef"
    mine = tmp_path / f".00001-x.npz.tmp-{os.getpid()}-cafecafe"
    other = tmp_path / "notes.txt"
    for p in (dead, mine, other):
        p.write_text("x")
    assert cache.remove_stale_temps(tmp_path) == 1
    assert not dead.exists() and mine.exists() and other.exists()


def test_discard_is_safe_when_racing(tmp_path, caplog):
    entry = tmp_path / "e"
    entry.mkdir()
    (entry / "f").write_text("x")
    cache.discard(entry, "test")
    cache.discard(entry, "test again")  # already gone: nothing happens
    assert list(tmp_path.iterdir()) == []


# -- end to end, with the real encoder ------------------------------------------------------------
@pytest.mark.slow
def test_real_encode_and_run_rebuild_a_corrupt_cache_entry(cli, tmp_path, monkeypatch):
    """Reproduction 3 with the real encoder, and two concurrent encodes of one entry."""
    import subprocess
    import sys

    from test_encoder import write_tiny_scenario

    monkeypatch.setenv("VEGASIM_CACHE", str(tmp_path / "cache"))
    scen = write_tiny_scenario(tmp_path / "scen", frames=3)
    args = [sys.executable, "-m", "vegasim", "encode", str(scen), "--no-progress", "--json"]
    procs = [
        subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)
    ]
    outs = [p.communicate(timeout=900) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    (entry,) = (tmp_path / "cache" / "streams").iterdir()
    assert C.StreamReader(entry).verify() == []
    _flip(entry / "gov_0000.safetensors")
    code, out, err = cli("encode", scen, "--out", tmp_path / "x", "--no-progress")
    assert code == 0 and "cached: nothing encoded" not in out, err
    assert C.StreamReader(tmp_path / "x").verify() == []
    code, out, err = cli("encode", scen, "--no-progress")
    assert code == 0 and "cached: nothing encoded" in out


def test_ground_truth_levels_read_back_as_float32_divisions():
    """Every stored uint16 level reads back as ``float32(q) / 65535`` computed in float32, the
    value the ground truth had before it went through the cache (scores depend on its bits)."""
    from vegasim.playback.groundtruth import _unquantize

    q = np.arange(65536, dtype=np.uint16).reshape(256, 256)
    got = _unquantize(q)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, q.astype(np.float32) / np.float32(65535.0))
