"""A stream is untrusted input: the manifest's digest, every value it brings in, chunk paths
confined to the stream, chunks checked against the manifest, and random damage (hypothesis)
that must end in a valid result or one clean line, never another exception or a hang."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_container import _write, edit_manifest

from vegasim.cli.main import main
from vegasim.codec import container as C
from vegasim.codec import integrity as I
from vegasim.errors import UserError


@pytest.fixture
def stream(tmp_path) -> Path:
    return _write(tmp_path)[0]


def open_and_verify(path: Path) -> list[str]:
    """Open a stream and check every chunk, as ``stream verify`` does."""
    return C.StreamReader(path).verify()


def one_line(cli, *args) -> str:
    code, out, err = cli(*args)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, (code, out, err)
    return err


# -- the digest: any edit of the manifest is caught --------------------------------------------
EDITS = {
    "n_gaussians": lambda d: d["objects"][0].update(n_gaussians=6),
    "nbytes": lambda d: d["govs"][0].update(nbytes=d["govs"][0]["nbytes"] + 1),
    "codec": lambda d: d.update(codec="tiny"),
    "n_frames": lambda d: d["scene"].update(n_frames=9),
    "bbox": lambda d: d["bboxes"][0][0][0].__setitem__(0, math.nan),
}


@pytest.mark.parametrize("edit", sorted(EDITS))
def test_an_edited_manifest_fails_its_digest(cli, stream, edit):
    """Reproduction 4: an edited manifest.json used to verify as ok and run with its numbers."""
    edit_manifest(stream, EDITS[edit], redigest=False)
    with pytest.raises(UserError, match=r"manifest.json: does not match manifest.sha256"):
        C.StreamReader(stream)
    for action in ("verify", "info"):
        err = one_line(cli, "stream", action, stream)
        assert f"{stream}/manifest.json: does not match manifest.sha256" in err


def test_digest_missing_or_malformed(stream):
    (stream / C.DIGEST).write_text("not a digest\n")
    with pytest.raises(UserError, match="manifest.sha256: not a digest line"):
        C.StreamReader(stream)
    (stream / C.DIGEST).unlink()
    with pytest.raises(UserError, match="no manifest.sha256: the manifest's digest is missing"):
        C.StreamReader(stream)


def test_a_format_1_stream_without_digest_is_still_read(tmp_path, monkeypatch, cli):
    from vegasim.codec import manifest as M

    monkeypatch.setattr(C, "FORMAT_VERSION", 1)
    monkeypatch.setattr(M, "FORMAT_VERSION", 1)
    path, truth = _write(tmp_path)
    monkeypatch.undo()
    (path / C.DIGEST).unlink()
    r = C.StreamReader(path)
    assert r.manifest.version == 1 and not r.digest_verified and r.verify() == []
    np.testing.assert_array_equal(r.load_gov(1).geometry(4, 7)[0], truth[4][7]["means"])
    code, out, err = cli("stream", "verify", path)
    assert code == 0 and "format 1: the manifest has no digest" in out, err


# -- behind the digest: a forged manifest (digest rewritten) is checked value by value --------
FORGED_AT_OPEN = [
    (
        lambda d: d["govs"][0].update(nbytes="12"),
        "govs[0].nbytes: expected an integer, got a string",
    ),
    (
        lambda d: d["govs"][0].update(nbytes=1e300),
        "govs[0].nbytes: expected an integer, got a number",
    ),
    (
        lambda d: d["govs"][0].update(nbytes=True),
        "govs[0].nbytes: expected an integer, got a boolean",
    ),
    (lambda d: d["govs"][0].update(nbytes=-5), "govs[0].nbytes: -5 is out of range"),
    (lambda d: d.update(codec="3dgs"), "colour: 'hash' does not fit codec '3dgs'"),
    (lambda d: d.update(codec="jpeg"), "codec: unknown codec 'jpeg'"),
    (lambda d: d["scene"].update(n_frames=9), "scene.n_frames: 9, but frames lists 5"),
    (lambda d: d["scene"].update(fps=math.inf), "scene.fps: inf is not a finite number"),
    (lambda d: d["scene"].update(fps=0), "scene.fps: 0 is not a finite number"),
    (
        lambda d: d["bboxes"][2][1][0].__setitem__(1, math.nan),
        "bboxes[2][1]: [[0.1, nan, 0.33333334], [1.5, 1.5, 1.5]] is not a box",
    ),
    (lambda d: d["bboxes"][0][0][0].__setitem__(0, 1e39), "bboxes[0][0]: [[inf, 0.0"),
    (
        lambda d: d["bboxes"][0][0][0].__setitem__(0, 9.0),
        "is not a box of finite float32 corners, min <= max",
    ),
    (lambda d: d["bboxes"][0][0][0].__setitem__(0, "0"), "bboxes[0][0]: expected numbers"),
    (lambda d: d["bboxes"].pop(), "bboxes: expected 5..5 entries, got 4"),
    (
        lambda d: d["govs"][1].update(chunk=d["govs"][0]["chunk"]),
        "govs[1].chunk: 'gov_0000.safetensors' is named by another GOV",
    ),
    (lambda d: d["govs"][0].update(sha256="xyz"), "govs[0].sha256: expected 64 lower-case hex"),
    (lambda d: d["govs"][0].update(dynamicity=[math.nan, 1.0]), "govs[0].dynamicity[0]: nan"),
    (lambda d: d["govs"][0].update(dynamicity=[2.0, 1.0]), "govs[0].dynamicity[0]: 2.0"),
    (lambda d: d["govs"][0].update(dynamicity=[1.0]), "govs[0].dynamicity: expected 2..2 entries"),
    (
        lambda d: d["govs"][0].update(dynamic_objects=[99]),
        "govs[0].dynamic_objects: object 99 is not in",
    ),
    (
        lambda d: d["govs"][0].update(residual_frames=[2, 1]),
        "govs[0].residual_frames: must be the frames",
    ),
    (lambda d: d["govs"][0].update(residual_frames=[1]), "govs[1].key_frame: 3: expected 2"),
    (lambda d: d["frames"][1].update(kind="key"), "frames[1].kind: 'key': expected 'residual'"),
    (lambda d: d["frames"][1].update(gov=1), "frames[1].gov: expected 0"),
    (
        lambda d: d["frames"][0].update(stored_objects=[3]),
        "frames[0].stored_objects: a key frame stores every",
    ),
    (
        lambda d: d["frames"][1].update(stored_objects=[7, 7]),
        "frames[1].stored_objects: lists an object twice",
    ),
    (lambda d: d["frames"][1].update(nbytes=1), "frames[1].nbytes: 1 is not the sum of its parts"),
    (lambda d: d["frames"][1]["parts"].update(evil=0), "frames[1].parts.evil: unknown part"),
    (
        lambda d: d["frames"][1]["parts"].update(means=0),
        "frames[1].nbytes: 176 is not the sum of its parts (128)",
    ),
    (lambda d: d["objects"].reverse(), "objects[1].id: 3: ids must be unique and ascending"),
    (lambda d: d["objects"][0].update(id=-1), "objects[0].id: -1 is out of range"),
    (
        lambda d: d["objects"][0].update(n_gaussians=2**40),
        "objects[0].n_gaussians: 1099511627776 is out",
    ),
    (lambda d: d["objects"][0].update(name="a\nb"), "objects[0].name: expected a printable string"),
    (
        lambda d: d["settings"]["encoder"].update(levels=10**9),
        "settings.encoder.levels: 1000000000 is out of range",
    ),
    (lambda d: d["settings"]["encoder"].update(levels="many"), "settings.encoder.levels:"),
    (lambda d: d["settings"].pop("encoder"), "settings.encoder: a hash-colour stream needs"),
    (
        lambda d: d["summary"].update(bytes_total=1),
        "summary.bytes_total: 1 does not match the GOVs",
    ),
    (lambda d: d["summary"].update(gaussians=10), "summary.gaussians: 10 does not match"),
    (
        lambda d: d["summary"].update(encoder_psnr_mean=math.inf),
        "summary.encoder_psnr_mean: inf is not a finite",
    ),
    (
        lambda d: d["summary"].update(encoder_psnr_mean="high"),
        "summary.encoder_psnr_mean: expected a number",
    ),
    (lambda d: d.update(version=True), "version: expected an integer (1, 2), got a boolean, true"),
    (
        lambda d: d.update(version="1"),
        'version: expected an integer (1, 2), got a string, "1"',
    ),  # said "'1' is not supported (this vegasim reads 1)"
    (
        lambda d: d.update(version=7),
        "stream format version 7 is not supported (this vegasim reads 1, 2)",
    ),
    (lambda d: d.pop("govs"), "missing key 'govs'"),
    (lambda d: d["govs"][0].pop("sha256"), "govs[0]: missing key 'sha256'"),
    (lambda d: d.update(frames={}), "frames: expected a list, got an object"),
]


@pytest.mark.parametrize("case", range(len(FORGED_AT_OPEN)))
def test_a_forged_manifest_value_is_one_line_naming_its_key(stream, case):
    edit, msg = FORGED_AT_OPEN[case]
    edit_manifest(stream, edit)
    with pytest.raises(UserError) as e:
        open_and_verify(stream)
    text = str(e.value)
    assert "\n" not in text and text.startswith(f"{stream}/manifest.json: "), text
    assert msg in text, text


BAD_CHUNK_NAMES = [
    "/etc/passwd",
    "../..",
    "../s.vega/gov_0000.safetensors",
    "sub/gov.safetensors",
    ".hidden",
    "manifest.json",
    "",
    "gov\x00.safetensors",
    "..",
    "a" * 200,
]


@pytest.mark.parametrize("name", BAD_CHUNK_NAMES)
def test_chunk_paths_stay_inside_the_stream(cli, stream, name):
    """Reproduction 4: a chunk entry of "/etc/passwd" or "../.." was read and hashed."""
    edit_manifest(stream, lambda d: d["govs"][0].update(chunk=name))
    with pytest.raises(UserError, match=r"govs\[0\].chunk: "):
        C.StreamReader(stream)
    err = one_line(cli, "stream", "verify", stream)
    assert "govs[0].chunk" in err and "manifest.json" in err


def test_symlinked_chunks_may_not_leave_the_stream(stream, tmp_path):
    chunk = stream / "gov_0000.safetensors"
    outside = tmp_path / "elsewhere.safetensors"
    shutil.move(chunk, outside)
    chunk.symlink_to(outside)
    bad = open_and_verify(stream)
    assert len(bad) == 1 and "gov_0000.safetensors: is a symlink out of the stream" in bad[0]
    chunk.unlink()
    shutil.move(outside, stream / "real-0.bin")
    chunk.symlink_to("real-0.bin")  # inside: fine
    assert open_and_verify(stream) == []


def test_a_chunk_that_is_not_a_regular_file_is_refused_without_blocking(stream):
    chunk = stream / "gov_0001.safetensors"
    chunk.unlink()
    os.mkfifo(chunk)  # opening a FIFO for reading would block forever
    bad = open_and_verify(stream)
    assert len(bad) == 1 and "gov_0001.safetensors: not a regular file" in bad[0]


def test_manifest_that_is_a_directory_or_fifo(cli, stream):
    """Reproduction 6: a manifest.json that is a directory gave a traceback."""
    mp = stream / C.MANIFEST
    mp.unlink()
    mp.mkdir()
    for action in ("info", "verify"):
        err = one_line(cli, "stream", action, stream)
        assert f"{mp}: is a directory, not a manifest.json file" in err
    mp.rmdir()
    os.mkfifo(mp)
    with pytest.raises(UserError, match="is not a regular file"):
        C.StreamReader(stream)


def test_manifest_nested_too_deep_or_not_utf8(stream):
    mp = stream / C.MANIFEST
    mp.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(UserError, match="nested too deeply"):
        C.StreamReader(stream)
    mp.write_bytes(b"\xff\xfe{}")
    with pytest.raises(UserError, match="not UTF-8"):
        C.StreamReader(stream)


# -- chunks against the manifest ----------------------------------------------------------------
def test_n_gaussians_is_checked_against_the_chunk(cli, stream):
    """Reproduction 4: a larger n_gaussians ran with the larger count (FPS 367.7 -> 49.95)."""
    edit_manifest(stream, lambda d: d["objects"][0].update(n_gaussians=6))
    r = C.StreamReader(stream)  # the manifest alone is consistent
    with pytest.raises(
        UserError,
        match=r"gov_0000.safetensors: tensor 'geom/0/3/means': .*\(object 3 has 6 Gaussians\)",
    ):
        r.load_gov(0)
    err = one_line(cli, "stream", "info", stream)  # info checks the headers before it reports
    assert "gov_0000.safetensors" in err and "6 Gaussians" in err


def test_nbytes_is_the_chunk_size(stream):
    edit_manifest(stream, lambda d: d["govs"][1].update(nbytes=d["govs"][1]["nbytes"] + 1))
    bad = open_and_verify(stream)
    assert (
        len(bad) == 1
        and "gov_0001.safetensors: size mismatch" in bad[0]
        and "govs[1].nbytes says" in bad[0]
    )


def _forge_chunk(stream: Path, g: int, tensors: dict, meta: dict | None = None) -> None:
    """Replace GOV ``g``'s chunk with these tensors and make the manifest agree (sha256,
    nbytes, digest), as someone crafting a stream would."""
    from safetensors.numpy import save

    blob = save(
        tensors, metadata=meta or {"vegasim": f"{C.FORMAT_NAME} {C.FORMAT_VERSION} gov {g}"}
    )
    (stream / f"gov_{g:04d}.safetensors").write_bytes(blob)
    edit_manifest(
        stream, lambda d: d["govs"][g].update(sha256=C.sha256_bytes(blob), nbytes=len(blob))
    )


def _tensors(stream: Path, g: int) -> dict:
    from safetensors.numpy import load

    return load((stream / f"gov_{g:04d}.safetensors").read_bytes())


def test_a_chunk_of_another_gov_is_refused(stream):
    blob = (stream / "gov_0000.safetensors").read_bytes()
    (stream / "gov_0001.safetensors").write_bytes(blob)
    edit_manifest(
        stream, lambda d: d["govs"][1].update(sha256=C.sha256_bytes(blob), nbytes=len(blob))
    )
    bad = open_and_verify(stream)
    assert (
        len(bad) == 1
        and "chunk metadata says 'vegasim-stream 2 gov 0', expected 'vegasim-stream 2 gov 1'"
        in bad[0]
    )


@pytest.mark.parametrize(
    "change,msg",
    [
        (
            lambda t: t.update({"evil/0": np.zeros(3, np.float32)}),
            "tensor 'evil/0' is not a stream tensor name",
        ),
        (
            lambda t: t.update({"geom/01/3/means": t["geom/1/7/means"]}),
            "tensor 'geom/01/3/means' is not a stream tensor",
        ),
        (lambda t: t.update({"geom/9/3/means": t["geom/1/7/means"]}), "frame 9 is not in GOV 0"),
        (
            lambda t: t.update({"geom/1/3/means": np.zeros((5, 3), np.float32)}),
            "object 3 is not among frames[1].stored_objects",
        ),
        (
            lambda t: t.update({"geom/1/7/means": np.zeros((4, 3), np.float64)}),
            "F64 [4, 3], expected F32/F16/I16",
        ),
        (lambda t: t.pop("geom/0/3/quats"), "lacks 'geom/0/3/quats'"),
        (lambda t: t.pop("colour/0/key/big_table"), "frame 0's key colour lacks big_table"),
        (
            lambda t: t.update({"colour/0/key/big_table": np.zeros((3, 2), np.float16)}),
            "expected F16",
        ),
        (
            lambda t: t.update({"sh/0/3": np.zeros((5, 1, 3), np.float32)}),
            "explicit SH in a 'hash'-colour stream",
        ),
    ],
)
def test_chunk_contents_are_checked_against_the_manifest(stream, change, msg):
    t = _tensors(stream, 0)
    change(t)
    _forge_chunk(stream, 0, t)
    bad = open_and_verify(stream)
    assert len(bad) == 1 and msg in bad[0] and "gov_0000.safetensors" in bad[0], bad


def test_non_finite_geometry_is_refused_when_decoded(stream):
    t = _tensors(stream, 0)
    t["geom/1/7/means"] = np.full((4, 3), np.nan, np.float32)
    _forge_chunk(stream, 0, t)
    gd = C.StreamReader(stream).load_gov(0)  # sizes and shapes are right
    with pytest.raises(UserError, match="tensor 'geom/1/7/means' holds values that are not finite"):
        gd.geometry(1, 7)


# -- random damage: one clean line or a valid result --------------------------------------------
@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> dict[str, bytes]:
    path, _ = _write(tmp_path_factory.mktemp("pristine"))
    return {p.name: p.read_bytes() for p in path.iterdir()}


def _exercise(files: dict[str, bytes]) -> None:
    """Write a stream from bytes, open it, verify it, decode every GOV's geometry: each step
    either works or raises a one-line UserError."""
    with tempfile.TemporaryDirectory() as d:
        root = Path(d) / "s.vega"
        root.mkdir()
        for name, blob in files.items():
            (root / name).write_bytes(blob)
        try:
            r = C.StreamReader(root)
            r.verify()
            r.check_headers()
            for g in range(r.n_govs):
                gd = r.load_gov(g)
                for f in gd.frames:
                    for o in r.manifest.object_ids:
                        gd.geometry(f, o)
        except UserError as e:
            assert "\n" not in str(e) and str(e)
        for action in ("info", "verify"):  # and the CLI prints a table or one line per problem
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main(["stream", action, str(root)])
            assert code in (0, 2) and "Traceback" not in err.getvalue()
            assert (code == 0) == (err.getvalue() == "")


def _flip(blob: bytes, flips: list[tuple[int, int]]) -> bytes:
    b = bytearray(blob)
    for pos, bit in flips:
        b[pos % len(b)] ^= 1 << bit
    return bytes(b)


flips = st.lists(st.tuples(st.integers(0, 2**20), st.integers(0, 7)), min_size=1, max_size=4)
FAST = settings(
    max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
LONG = settings(
    max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _manifest_flips(pristine, fl, redigest):
    files = dict(pristine)
    files[C.MANIFEST] = _flip(files[C.MANIFEST], fl)
    if redigest:
        files[C.DIGEST] = I.digest_text(files[C.MANIFEST]).encode()
    _exercise(files)


def _chunk_flips(pristine, fl, g):
    """Flipped chunk bytes with the manifest made to agree (sha256, nbytes, digest): what
    the header checks and the decoder see."""
    files = dict(pristine)
    name = f"gov_{g:04d}.safetensors"
    files[name] = _flip(files[name], fl)
    data = json.loads(files[C.MANIFEST])
    data["govs"][g].update(sha256=C.sha256_bytes(files[name]), nbytes=len(files[name]))
    files[C.MANIFEST] = C.dump_manifest(data).encode()
    files[C.DIGEST] = I.digest_text(files[C.MANIFEST]).encode()
    _exercise(files)


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=6,
)


def _paths(x, prefix=()):
    """Every path into a JSON value (keys and indices)."""
    yield prefix
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(x, list):
        for i, v in enumerate(x[:3]):  # the first few entries of long lists are enough
            yield from _paths(v, (*prefix, i))


def _random_edit(pristine, data_choice, value, delete):
    data = json.loads(pristine[C.MANIFEST])
    paths = [p for p in _paths(data) if p]
    path = data_choice.draw(st.sampled_from(paths))
    node = data
    for k in path[:-1]:
        node = node[k]
    if delete and isinstance(node, dict):
        del node[path[-1]]
    else:
        node[path[-1]] = value
    files = dict(pristine)
    files[C.MANIFEST] = C.dump_manifest(data).encode()
    files[C.DIGEST] = I.digest_text(files[C.MANIFEST]).encode()
    _exercise(files)


@FAST
@given(fl=flips, redigest=st.booleans())
def test_random_manifest_byte_flips(pristine, fl, redigest):
    _manifest_flips(pristine, fl, redigest)


@FAST
@given(fl=flips, g=st.integers(0, 1))
def test_random_chunk_byte_flips(pristine, fl, g):
    _chunk_flips(pristine, fl, g)


@FAST
@given(data_choice=st.data(), value=json_values, delete=st.booleans())
def test_random_manifest_edits(pristine, data_choice, value, delete):
    _random_edit(pristine, data_choice, value, delete)


@pytest.mark.slow
@LONG
@given(fl=flips, redigest=st.booleans())
def test_random_manifest_byte_flips_long(pristine, fl, redigest):
    _manifest_flips(pristine, fl, redigest)


@pytest.mark.slow
@LONG
@given(fl=flips, g=st.integers(0, 1))
def test_random_chunk_byte_flips_long(pristine, fl, g):
    _chunk_flips(pristine, fl, g)


@pytest.mark.slow
@LONG
@given(data_choice=st.data(), value=json_values, delete=st.booleans())
def test_random_manifest_edits_long(pristine, data_choice, value, delete):
    _random_edit(pristine, data_choice, value, delete)
