"""Export a scene as standard 3DGS files that other tools can open.

``vegasim scene PRESET_OR_SCENARIO --out DIR`` writes one 3DGS PLY per frame
(``frame_00000.ply``, ..., with an extra ``int object_id`` property), ``cameras.json`` (the
scene's training rig in the 3DGS layout, at the scenario's render resolution) and
``labels.json`` (the object id of every Gaussian, and each object's name, role and size).
The folder reads back as ``scene.source = "ply-sequence"``.

The argument is a preset name (``kitchen``) or a scenario file. The size is printed first;
more than 4 GB needs ``--force`` (a whole preset can be tens of GB). ``--frames a:b`` exports a
Python-style half-open range of frames. The export is written to a hidden temporary folder
beside DIR and renamed when complete, so an interrupted export never looks finished. A
non-empty DIR is only replaced with ``--force``, and only when it holds nothing but a previous
export (:mod:`vegasim.outdir`: its marker, or exactly an older export's files).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from .. import outdir

HELP = "export a scene as per-frame 3DGS PLYs, cameras.json and labels.json"
LIMIT_BYTES = 4 * 10**9


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", metavar="PRESET_OR_SCENARIO", help="a preset name or a scenario file")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument(
        "--frames", default=":", metavar="A:B",
        help="frames to export, a Python-style half-open range (0:30; --frames=-10: for the last ten)",
    )  # fmt: skip
    p.add_argument(
        "--force", action="store_true",
        help="allow more than 4 GB, and replace a previous export in DIR",
    )  # fmt: skip


def parse_frames(text: str, n_frames: int) -> range:
    """``a:b`` (either end optional, negatives count from the end, as Python slices) ->
    a non-empty range within ``0..n_frames``; else a one-line :class:`UserError`."""
    from ..errors import UserError

    m = re.fullmatch(r"\s*(-?\d+)?\s*:\s*(-?\d+)?\s*", text)
    if m is None:
        raise UserError(f"expected A:B (e.g. 0:30, 10:, :-1), got {text!r}", where="--frames")
    a = int(m.group(1)) if m.group(1) is not None else None
    b = int(m.group(2)) if m.group(2) is not None else None
    r = range(n_frames)[slice(a, b)]
    if len(r) == 0:
        raise UserError(
            f"{text!r} selects no frames of a {n_frames}-frame scene (valid: 0..{n_frames})",
            where="--frames",
        )
    return r


def _scenario(arg: str):
    """A scenario file (an existing path or a ``.toml`` name) or a bare preset name."""
    from ..scenario import Scenario, SceneConfig, load_scenario

    p = Path(arg)
    if p.suffix.lower() == ".toml" or p.exists():
        return load_scenario(p)
    return Scenario(name=arg, scene=SceneConfig(preset=arg))


def _human(nbytes: int) -> str:
    for unit, div in (("GB", 10**9), ("MB", 10**6), ("kB", 10**3)):
        if nbytes >= div:
            return f"{nbytes / div:.2f} {unit}"
    return f"{nbytes} B"


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..camera import write_cameras_json
    from ..errors import UserError
    from ..scene import build_scene
    from ..scene.labels import write_labels_json
    from ..scene.ply import write_ply

    out: Path = args.out
    if outdir.check(out, outdir.SCENE) == "ours" and not args.force:
        msg = "folder is not empty (use --force to replace a previous export)"
        raise UserError(msg, where=str(out))

    scenario = _scenario(args.scene)
    from ..preflight import check_scene_fits

    check_scene_fits(scenario)  # a preset scaled a hundredfold is refused before it is built
    scene = build_scene(scenario)
    frames = parse_frames(args.frames, scene.n_frames)
    first = scene.frame(frames[0])
    k1 = first.sh.shape[1] - 1
    per_gaussian = 4 * (3 + 3 + 3 + 3 * k1 + 1 + 3 + 4) + 4  # floats + int32 object_id
    total = len(frames) * first.n * per_gaussian
    sys.stdout.write(
        f"{scene.name}: {len(frames)} frames x {first.n:,} Gaussians x {per_gaussian} bytes "
        f"= {_human(total)}\n"
    )
    sys.stdout.flush()
    if total > LIMIT_BYTES and not args.force:
        raise UserError(
            f"export would write {_human(total)} (more than {_human(LIMIT_BYTES)}); "
            "pass --force, or fewer --frames",
            where=str(out),
        )

    with outdir.StagedDir(out, outdir.SCENE) as staged, staged.writing():
        tmp = staged.tmp
        width, height = scenario.render.width, scenario.render.height
        write_cameras_json(tmp / "cameras.json", scene.rig(width, height))
        write_labels_json(tmp / "labels.json", first.object_ids, scene.objects)
        for i in tqdm(frames, desc=f"export {scene.name}", unit="frame", file=sys.stderr):
            g = first if i == frames[0] else scene.frame(i)
            write_ply(tmp / f"frame_{i:05d}.ply", g)
        staged.commit()  # checked above: empty, or a previous export
    sys.stdout.write(f"wrote {len(frames)} frames, cameras.json and labels.json to {out}\n")
    return 0
