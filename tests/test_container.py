"""The stream container: round trip, quantisation, checksums, truncation, versions, atomicity,
the manifest digest, chunk paths and chunk contents checked against the manifest."""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest

from vegasim.codec import container as C
from vegasim.codec import integrity as I
from vegasim.errors import UserError

SMALL_ENC = {
    "levels": 2,
    "features": 2,
    "base_resolution": 2,
    "finest_resolution": 4,
    "big_log2_table": 8,
    "tiny_log2_table": 4,
    "mlp_hidden": 4,
    "mlp_layers": 1,
}
"""A colour codec small enough that its tensors are a few hundred bytes."""


def small_spec():
    return C.colour_spec_from({"encoder": SMALL_ENC}, "test")


def colour_tensors(frame: int, part: str) -> dict[str, np.ndarray]:
    """Zero colour tensors of the right names, dtypes and shapes for :data:`SMALL_ENC`."""
    out = {}
    for name, (dt, shape) in I.colour_shapes(small_spec())[part].items():
        a = np.zeros(shape, {"F16": np.float16, "F32": np.float32}[dt])
        if name == "aabb":
            a = np.array([[-1, -1, -1], [1, 1, 1]], np.float32)
        out[C.colour_prefix(frame, part) + name] = a
    return out


def _obj(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    q = rng.normal(size=(n, 4)).astype(np.float32)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return {
        "means": rng.normal(size=(n, 3)).astype(np.float32),
        "quats": q,
        "scales": np.exp(rng.normal(-3, 1, size=(n, 3))).astype(np.float32),
        "opacities": rng.uniform(0, 1, size=n).astype(np.float32),
    }


def _write(
    tmp_path,
    quant: str = "none",
    name: str = "s.vega",
    codec: str = "vega",
    *,
    force: bool = False,
    summary: dict | None = None,
):
    """Two GOVs (frames 0-2 and 3-4) of two objects (ids 3 and 7); object 7 is dynamic and
    changes only its means in residual frames. ``vega``: hash colour (a key colour per GOV,
    a tiny table per residual frame); ``base``: explicit SH in key frames only. ``force``
    and ``summary`` as for a cache entry. Returns (path, truth[frame][obj])."""
    rng = np.random.default_rng(0)
    objects = [C.ObjectEntry(3, "table", 5), C.ObjectEntry(7, "ball", 4)]
    truth: dict[int, dict[int, dict[str, np.ndarray]]] = {}
    path = tmp_path / name
    colour = C.CODEC_COLOUR[codec]
    with C.StreamWriter(path, force=force) as w:
        for g, (key, res) in enumerate([(0, [1, 2]), (3, [4])]):
            tensors: dict[str, np.ndarray] = {}
            stored = {key: [3, 7]}
            truth[key] = {o.id: _obj(rng, o.n_gaussians) for o in objects}
            for oid, attrs in truth[key].items():
                for a, v in attrs.items():
                    tensors[C.geom_key(key, oid, a)] = v
                if colour == "sh":
                    tensors[C.sh_key(key, oid)] = np.full(
                        (attrs["means"].shape[0], 4, 3), oid, np.float32
                    )
            if colour == "hash":
                tensors.update(colour_tensors(key, "key"))
            for f in res:
                moved = dict(truth[key][7])
                moved["means"] = moved["means"] + np.float32(0.1 * f)
                truth[f] = {3: truth[key][3], 7: moved}
                for suffix, arr in C.encode_attr("means", moved["means"], quant).items():
                    tensors[C.geom_key(f, 7, "means") + suffix] = arr
                if colour == "hash":
                    tensors.update(colour_tensors(f, "residual"))
                stored[f] = [7]
            w.write_gov(
                g,
                key_frame=key,
                residual_frames=res,
                tensors=tensors,
                stored_objects=stored,
                dynamicity=[0.1, 1.0],
                dynamic_objects=[7],
            )
        boxes = np.zeros((5, 2, 2, 3), np.float32)
        boxes[:, :, 1] = 1.5
        boxes[2, 1, 0] = [0.1, 0.2, 1 / 3]
        m = C.build_manifest(
            codec=codec,
            colour=colour,
            settings={"encoder": SMALL_ENC},
            scene={"name": "t", "fps": 30.0, "n_frames": 5},
            objects=objects,
            govs=w.govs,
            frames=w.frames,
            bboxes=boxes,
            summary=summary or {"encoder_psnr_mean": 40.0},
        )
        w.write_manifest(m)
        w.commit()
    return path, truth


def edit_manifest(path, change, *, redigest: bool = True) -> None:
    """Apply ``change(data)`` to a stream's manifest; ``redigest`` rewrites its digest too (as
    whoever forges a stream would), so that the checks behind the digest are what is tested."""
    mp = path / C.MANIFEST
    data = json.loads(mp.read_text())
    change(data)
    blob = C.dump_manifest(data).encode()
    mp.write_bytes(blob)
    if redigest:
        (path / C.DIGEST).write_text(I.digest_text(blob))


def test_round_trip(tmp_path):
    path, truth = _write(tmp_path)
    r = C.StreamReader(path)
    m = r.manifest
    assert m.version == C.FORMAT_VERSION == 2 and m.codec == "vega" and m.n_frames == 5
    assert r.digest_verified
    assert [o.id for o in m.objects] == [3, 7] and m.n_gaussians == 9
    assert [r.gov_of(f) for f in range(5)] == [0, 0, 0, 1, 1]
    assert m.bboxes.shape == (5, 2, 2, 3)
    assert m.bboxes[2, 1, 0, 2] == np.float32(1 / 3)  # float32 survives the JSON exactly
    assert m.govs[1].dynamic_objects == (7,) and m.govs[0].dynamicity == (0.1, 1.0)
    assert m.frames[1].kind == "residual" and m.frames[1].stored_objects == (7,)
    assert m.frames[0].stored_objects == (3, 7)
    spec = small_spec()
    for g in range(2):
        gd = r.load_gov(g)
        for f in gd.frames:
            for oid in (3, 7):
                got = gd.geometry(f, oid)
                for a, v in zip(C.ATTRS, got):
                    np.testing.assert_array_equal(v, truth[f][oid][a])
        assert gd.colour_tensors(gd.key_frame, "residual") is None
        assert set(gd.colour_tensors(gd.frames[1], "residual")) == {"tiny_table"}
        assert gd.key_colour.big_table.shape == (spec.big.n_entries, 2)
        # One key colour per GOV, whichever frame asks: its decoders share one float32 table.
        kc = gd.big_colour(gd.frames[-1])
        assert kc is gd.key_colour
        assert kc.table_f32.dtype == np.float32 and kc.table_f32 is kc.table_f32
        np.testing.assert_array_equal(kc.table_f32, kc.big_table.astype(np.float32))
    # Frame sizes by part: residual frame 1 stores 4 means (48 B) and a tiny table.
    f1 = m.frames[1]
    assert (
        f1.parts == {"means": 48, "tiny_hash": spec.tiny_nbytes}
        and f1.nbytes == 48 + spec.tiny_nbytes
    )
    f0 = m.frames[0]
    assert f0.parts["big_hash"] == spec.big_nbytes + 24  # the table and its aabb
    assert f0.parts["quats"] == 9 * 16 and f0.parts["opacities"] == 9 * 4
    assert m.govs[0].nbytes == (path / "gov_0000.safetensors").stat().st_size
    assert sum(f.nbytes for f in m.frames if f.gov == 0) == sum(m.govs[0].parts.values())
    assert r.verify() == []


def test_round_trip_sh(tmp_path):
    path, truth = _write(tmp_path, codec="base")
    r = C.StreamReader(path)
    assert r.manifest.colour == "sh" and r.verify() == []
    gd = r.load_gov(1)
    np.testing.assert_array_equal(gd.sh(gd.frames[-1], 7), 7.0)  # from the key frame
    np.testing.assert_array_equal(gd.geometry(4, 7)[0], truth[4][7]["means"])


def test_manifest_digest_is_written_and_checkable_without_vegasim(tmp_path):
    import hashlib

    path, _ = _write(tmp_path)
    line = (path / C.DIGEST).read_text()
    assert (
        line == f"{hashlib.sha256((path / C.MANIFEST).read_bytes()).hexdigest()}  manifest.json\n"
    )


def test_deterministic_bytes(tmp_path):
    a, _ = _write(tmp_path, name="a")
    b, _ = _write(tmp_path, name="b")
    for f in ("manifest.json", "manifest.sha256", "gov_0000.safetensors", "gov_0001.safetensors"):
        assert (a / f).read_bytes() == (b / f).read_bytes()


@pytest.mark.parametrize("mode,tol", [("fp16", 2e-3), ("int16", 1e-4)])
def test_quantised_round_trip(tmp_path, mode, tol):
    path, truth = _write(tmp_path, quant=mode)
    gd = C.StreamReader(path).load_gov(0)
    got = gd.geometry(2, 7)[0]
    span = np.ptp(truth[2][7]["means"], axis=0)
    assert np.abs(got - truth[2][7]["means"]).max() <= tol * max(1.0, span.max())
    assert C.StreamReader(path).manifest.frames[2].parts["means"] == (
        24 if mode == "fp16" else 24 + 24
    )


def test_int16_attributes_analytic():
    rng = np.random.default_rng(1)
    a = _obj(rng, 1000)
    for attr, v in a.items():
        enc = C.encode_attr(attr, v, "int16")
        assert enc[""].dtype == np.int16
        dec = C.decode_attr(attr, enc[""], enc[".range"])
        if attr == "scales":  # log domain: relative error bounded by half a step of log range
            step = np.ptp(np.log(v), axis=0) / C.INT16_LEVELS
            assert np.all(np.abs(np.log(dec) - np.log(v)) <= step / 2 + 1e-6)
        elif attr == "quats":
            assert np.allclose(np.linalg.norm(dec, axis=1), 1, atol=1e-6)
            assert np.abs(dec - v).max() < 1e-4
        else:
            step = np.ptp(v.reshape(len(v), -1), axis=0) / C.INT16_LEVELS
            assert np.all(np.abs(dec - v).reshape(len(v), -1) <= step / 2 + 1e-6)
    # a constant attribute survives exactly
    const = np.full((5, 3), 2.5, np.float32)
    e = C.encode_attr("means", const, "int16")
    np.testing.assert_array_equal(C.decode_attr("means", e[""], e[".range"]), const)


def test_corrupt_chunk_names_it(tmp_path):
    path, _ = _write(tmp_path)
    chunk = path / "gov_0001.safetensors"
    blob = bytearray(chunk.read_bytes())
    blob[len(blob) // 2] ^= 0x01
    chunk.write_bytes(bytes(blob))
    r = C.StreamReader(path)
    r.load_gov(0)  # the other chunk is fine
    with pytest.raises(UserError) as e:
        r.load_gov(1)
    msg = str(e.value)
    assert "\n" not in msg and "gov_0001.safetensors" in msg
    assert r.manifest.govs[1].sha256 in msg and C.sha256_bytes(bytes(blob)) in msg
    bad = r.verify()
    assert len(bad) == 1 and "gov_0001.safetensors" in bad[0]


def test_a_chunk_is_hashed_once_while_unchanged_and_again_after_a_write(tmp_path, monkeypatch):
    path, _ = _write(tmp_path)
    hashed = []
    real = C.sha256_bytes
    monkeypatch.setattr(C, "sha256_bytes", lambda b: hashed.append(len(b)) or real(b))
    C.StreamReader(path).check()
    C.StreamReader(path).check()  # just written: not yet settled, so hashed each time
    assert len(hashed) == 4
    hour_ago = time.time() - 3600
    for chunk in path.glob("gov_*.safetensors"):
        os.utime(chunk, (hour_ago, hour_ago))
    C.StreamReader(path).check()
    n = len(hashed)
    C.StreamReader(path).check()  # another reader, same process, files untouched
    C.StreamReader(path).load_gov(1)
    assert len(hashed) == n == 6
    # The same number of bytes, one bit flipped in place: its times change, so it is hashed
    # again and refused, by the reader that verified it before too.
    chunk = path / "gov_0001.safetensors"
    blob = bytearray(chunk.read_bytes())
    blob[len(blob) // 2] ^= 0x01
    with open(chunk, "r+b") as f:
        f.write(bytes(blob))
    with pytest.raises(UserError, match="gov_0001.safetensors: checksum mismatch"):
        C.StreamReader(path).load_gov(1)
    assert len(hashed) == n + 1


def test_a_chunk_that_changed_while_it_was_read_is_hashed(tmp_path, monkeypatch):
    from types import SimpleNamespace

    path, _ = _write(tmp_path)
    hour_ago = time.time() - 3600
    for chunk in path.glob("gov_*.safetensors"):
        os.utime(chunk, (hour_ago, hour_ago))
    C.StreamReader(path).check()  # every chunk's state remembered as good
    hashed = []
    real_hash, real_fstat = C.sha256_bytes, os.fstat
    monkeypatch.setattr(C, "sha256_bytes", lambda b: hashed.append(len(b)) or real_hash(b))
    calls = []

    def fstat(fd):  # the state before the read differs; after it, it is the good one again
        st = real_fstat(fd)
        calls.append(fd)
        if len(calls) % 2:
            return SimpleNamespace(**{k: getattr(st, k) for k in dir(st) if k.startswith("st_")}
                                   | {"st_mtime_ns": st.st_mtime_ns + 1})  # fmt: skip
        return st

    monkeypatch.setattr(C.os, "fstat", fstat)
    C.StreamReader(path).load_gov(0)
    assert len(hashed) == 1


def test_a_preflight_of_a_chunk_hashed_before_reads_its_header_alone(tmp_path, monkeypatch):
    path, _ = _write(tmp_path)
    hour_ago = time.time() - 3600
    for chunk in path.glob("gov_*.safetensors"):
        os.utime(chunk, (hour_ago, hour_ago))
    C.StreamReader(path).check()  # hashed, and remembered
    reads = []
    real = C.StreamReader.read_chunk_bytes
    monkeypatch.setattr(
        C.StreamReader, "read_chunk_bytes", lambda self, g: reads.append(g) or real(self, g)
    )
    assert C.StreamReader(path).verify() == []
    assert reads == []
    # Changed in place, same size: read and hashed again, and refused.
    chunk = path / "gov_0001.safetensors"
    blob = bytearray(chunk.read_bytes())
    blob[len(blob) // 2] ^= 0x01
    with open(chunk, "r+b") as f:
        f.write(bytes(blob))
    (bad,) = C.StreamReader(path).verify()
    assert "gov_0001.safetensors: checksum mismatch" in bad
    assert reads == [1]
    # Another file put in its place (a new inode): likewise.
    chunk.unlink()
    chunk.write_bytes(bytes(blob))
    os.utime(chunk, (hour_ago, hour_ago))
    (bad,) = C.StreamReader(path).verify()
    assert "checksum mismatch" in bad and reads == [1, 1]


def test_truncated_and_missing_chunk(tmp_path):
    path, _ = _write(tmp_path)
    chunk = path / "gov_0000.safetensors"
    n = chunk.stat().st_size
    chunk.write_bytes(chunk.read_bytes()[:100])
    with pytest.raises(
        UserError,
        match=f"gov_0000.safetensors: size mismatch: 100 bytes, govs.0..nbytes says {n:,}",
    ):
        C.StreamReader(path).load_gov(0)
    chunk.unlink()
    with pytest.raises(UserError, match="gov_0000.safetensors: chunk file missing"):
        C.StreamReader(path).load_gov(0)


def test_unknown_version_and_not_a_stream(tmp_path):
    path, _ = _write(tmp_path)
    edit_manifest(path, lambda d: d.update(version=99), redigest=False)
    with pytest.raises(UserError, match="version 99 is not supported"):  # before the digest
        C.StreamReader(path)
    edit_manifest(path, lambda d: d.update(format="something-else"))
    with pytest.raises(UserError, match="not a vegasim stream"):
        C.StreamReader(path)
    edit_manifest(path, lambda d: (d.update(format=C.FORMAT_NAME, version=2), d.pop("objects")))
    with pytest.raises(UserError, match="manifest.json: missing key 'objects'"):
        C.StreamReader(path)
    with pytest.raises(UserError, match="not a stream folder"):
        C.StreamReader(tmp_path / "nope")


def test_atomic_write_leaves_nothing(tmp_path):
    target = tmp_path / "x.vega"
    with pytest.raises(RuntimeError):
        with C.StreamWriter(target) as w:
            w.write_gov(
                0,
                key_frame=0,
                residual_frames=[],
                stored_objects={0: [1]},
                tensors={C.geom_key(0, 1, "means"): np.zeros((2, 3), np.float32)},
            )
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    # A temporary folder left by a killed process has no manifest and a hidden name.
    w = C.StreamWriter(target)
    assert w.tmp.name.startswith(".") and not target.exists()
    with pytest.raises(UserError, match="not a finished stream"):
        C.StreamReader(w.tmp)
    w.abort()
    assert list(tmp_path.iterdir()) == []


def test_stale_temp_of_a_dead_writer_is_removed(tmp_path):
    target = tmp_path / "x.vega"
    stale = tmp_path / ".x.vega.tmp-999999999-deadbeef"  # no such process
    stale.mkdir()
    (stale / "gov_0000.safetensors").write_bytes(b"partial")
    w = C.StreamWriter(target)
    assert not stale.exists() and w.tmp.exists()
    w.abort()


def test_existing_stream_needs_force(tmp_path):
    path, _ = _write(tmp_path)
    with pytest.raises(UserError, match="already exists"):
        C.StreamWriter(path)
    w = C.StreamWriter(path, force=True)
    w.abort()
    assert C.StreamReader(path).manifest.n_frames == 5  # the old stream is untouched


def test_part_names():
    assert C.part_of("geom/12/3/scales.range") == (12, "scales")
    assert C.part_of("colour/4/key/mlp.w0") == (4, "mlp")
    assert C.part_of("colour/4/key/table") == (4, "big_hash")
    assert C.part_of("colour/5/residual/table") == (5, "tiny_hash")
    assert C.part_of("sh/0/1") == (0, "sh")
    with pytest.raises(ValueError):
        C.part_of("junk")
