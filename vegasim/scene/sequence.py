"""Scene sources made of 3DGS PLY files.

- :class:`PlySequence`: a folder of per-frame 3DGS PLYs, the paper's uncompressed per-frame
  baseline (and what ``vegasim scene`` writes). Frames are read on demand, at most two held.
- :class:`PlyMotion`: one static PLY made dynamic by scripted per-object rigid motions
  (:mod:`vegasim.scene.motion`).

Both order each frame's Gaussians by object id, then by their order in the file (a stable
sort), so Gaussian identity is stable across frames as :mod:`vegasim.scene.base` requires.

Orientation: vegasim's synthetic worlds are y-up, but a PLY trained from COLMAP poses is
usually y-down. The real scene (``fruit_drops_minimal.ply``) is a flat card of lettering at
z ≈ -2.1 whose text reads upright only for a camera on its +z side looking down -z with world
up = -y (and its unlabelled backing lies behind the letters, at lower z, from that side). So
PLY sources default to ``up = (0, -1, 0)`` and place their rig on the ``front = (0, 0, 1)``
side of the scene; both can be overridden (``scene.up`` / ``scene.front``), and a folder's
``cameras.json`` replaces the generated rig altogether.
"""

from __future__ import annotations

import hashlib
import logging
import math
import re
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..camera import Camera, read_cameras_json
from ..errors import UserError
from ..gaussians import Gaussians
from .base import ObjectInfo, SceneSource
from .labels import Labels, resolve_labels
from .motion import Motion, apply_rigid, compose, parse_motion
from .ply import read_ply_file

log = logging.getLogger(__name__)

PLY_UP = (0.0, -1.0, 0.0)  # COLMAP / 3DGS convention, and what the real scene shows
PLY_FRONT = (0.0, 0.0, 1.0)  # the side of the real scene its lettering faces
RIG_FOV_DEG = 60.0
RIG_CAMERAS = 20
FULL_HASH_LIMIT = 64 << 20  # hash file bytes up to this total size; above: name+size+mtime


# -- shared helpers ----------------------------------------------------------------------
def file_fingerprint(path: Path, *, full: bool = True) -> dict[str, Any]:
    """What identifies a file's content for a content hash: its sha256 when ``full``, else
    its name, size and mtime_ns (cheap for multi-GB sequences)."""
    st = path.stat()
    if not full:
        return {"name": path.name, "size": st.st_size, "mtime_ns": st.st_mtime_ns}
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return {"name": path.name, "size": st.st_size, "sha256": h.hexdigest()}


def _unit(v: Sequence[float], what: str) -> np.ndarray:
    a = np.asarray(v, np.float64).reshape(3)
    n = float(np.linalg.norm(a))
    if not math.isfinite(n) or n == 0:
        raise UserError(f"{what} must be a non-zero [x, y, z] vector (got {list(v)})")
    return a / n


def arc_rig(
    lo: np.ndarray, hi: np.ndarray, width: int, height: int, *,
    up: np.ndarray, front: np.ndarray, n: int = RIG_CAMERAS,
) -> list[Camera]:  # fmt: skip
    """A front-arc training rig (:func:`vegasim.scene.rigs.front_arc`) on the ``front`` side of
    bounds ``lo``/``hi`` [3], far enough for the whole scene to fit the horizontal field of
    view."""
    from .rigs import front_arc

    centre = (np.asarray(lo, np.float64) + np.asarray(hi, np.float64)) / 2
    half_diag = max(float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))) / 2, 1e-3)
    radius = 1.2 * half_diag / math.tan(math.radians(RIG_FOV_DEG) / 2)
    return front_arc(
        centre, radius, n=n, width=width, height=height, fov_x_deg=RIG_FOV_DEG,
        up=tuple(up), facing=tuple(front),
    )  # fmt: skip


def _object_slices(ids_sorted: np.ndarray) -> dict[int, slice]:
    """Object id -> its contiguous slice in an id-sorted array."""
    uniq, starts, counts = np.unique(ids_sorted, return_index=True, return_counts=True)
    return {int(i): slice(int(s), int(s + c)) for i, s, c in zip(uniq, starts, counts)}


# -- a folder of per-frame PLYs ----------------------------------------------------------
_FRAME_NO = re.compile(r"(\d+)(?!.*\d)")


class PlySequence(SceneSource):
    """A folder of per-frame 3DGS PLYs (``frame_00000.ply``, ...; ordered by the last number
    in each file name).

    Labels, in order: ``labels`` (a sidecar file for every frame), the folder's
    ``labels.json`` (written by ``vegasim scene``), each frame's own ``object_id``, else a
    k-means++ clustering of frame 0 applied to every frame. Every frame must hold the same
    number of Gaussians per object (checked when the frame is read; a mismatch is a
    :class:`UserError` naming the frame file). A ``cameras.json`` in the folder gives the
    training rig; otherwise a front arc around the bounds."""

    def __init__(
        self,
        folder: str | Path,
        labels: str | Path | None = None,
        fps: float = 30.0,
        frames: int = 0,
        *,
        cluster_objects: int = 8,
        seed: int = 0,
        up: Sequence[float] = PLY_UP,
        front: Sequence[float] = PLY_FRONT,
        cache_frames: int = 2,
    ) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise UserError("PLY sequence folder not found", where=str(self.folder))
        self.files = self._list_frames(self.folder)
        for side in ("cameras.json", "labels.json"):
            sp = self.folder / side
            if sp.exists() and not sp.is_file():
                raise UserError(
                    f"{side} is {'a folder' if sp.is_dir() else 'not a regular file'}; "
                    "a PLY folder's sidecars must be files",
                    where=str(self.folder),
                )
        self.name = self.folder.name
        self.fps = float(fps)
        self.n_frames = len(self.files) if frames <= 0 else min(frames, len(self.files))
        self.up = _unit(up, "scene.up")
        self.front = _unit(front, "scene.front")
        self.cluster_objects = cluster_objects
        self.seed = seed
        self._cache: OrderedDict[int, Gaussians] = OrderedDict()
        self._cache_size = max(1, cache_frames)
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None

        sidecar = Path(labels) if labels else None
        if sidecar is None and (self.folder / "labels.json").is_file():
            sidecar = self.folder / "labels.json"
        self.labels_path = sidecar
        first = read_ply_file(self.files[0])
        self._per_frame_ids = sidecar is None and first.has_object_ids
        lab = resolve_labels(first, sidecar, cluster_objects=cluster_objects, seed=seed)
        self.labels = lab
        self._fixed_ids = None if self._per_frame_ids else lab.ids
        self._n = first.n
        self._sh_k = first.gaussians.sh.shape[1]
        ids_sorted = np.sort(lab.ids, kind="stable")
        self._slices = _object_slices(ids_sorted)
        self._objects = lab.object_infos()
        self._put(0, self._order(first.gaussians, lab.ids))
        log.info("%s: %d frames, %d Gaussians, %d objects (labels: %s)", self.name,
                 self.n_frames, self._n, len(self._objects), lab.source or "per-frame object_id")  # fmt: skip

    @staticmethod
    def _list_frames(folder: Path) -> list[Path]:
        plys = sorted(p for p in folder.iterdir() if p.suffix.lower() == ".ply" and p.is_file())
        if not plys:
            raise UserError("no .ply files in the PLY sequence folder", where=str(folder))
        numbered: dict[int, Path] = {}
        for p in plys:
            m = _FRAME_NO.search(p.stem)
            if m is None:
                raise UserError(f"PLY file name has no frame number: {p.name}", where=str(folder))
            k = int(m.group(1))
            if k in numbered:
                msg = f"frame number {k} appears twice ({numbered[k].name}, {p.name})"
                raise UserError(msg, where=str(folder))
            numbered[k] = p
        return [numbered[k] for k in sorted(numbered)]

    # -- SceneSource --
    @property
    def objects(self) -> tuple[ObjectInfo, ...]:
        return self._objects

    def frame(self, index: int) -> Gaussians:
        self.check_index(index)
        if index in self._cache:
            self._cache.move_to_end(index)
            return self._cache[index]
        g = self._load(index)
        self._put(index, g)
        return g

    def _put(self, index: int, g: Gaussians) -> None:
        self._cache[index] = g
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)

    def _load(self, index: int) -> Gaussians:
        path = self.files[index]
        pf = read_ply_file(path)
        where = str(path)
        if pf.gaussians.sh.shape[1] != self._sh_k:
            raise UserError(
                f"SH degree {pf.gaussians.sh_degree} differs from frame 0's "
                f"({self.files[0].name}: degree {int(math.isqrt(self._sh_k)) - 1})",
                where=where,
            )
        if self._per_frame_ids:
            if not pf.has_object_ids:
                msg = f"no object_id property, but frame 0 ({self.files[0].name}) has one"
                raise UserError(msg, where=where)
            ids = pf.gaussians.object_ids
            self._check_counts(ids, where)
        else:
            if pf.n != self._n:
                src = self.labels_path.name if self.labels_path else "clustering of frame 0"
                raise UserError(
                    f"{pf.n} Gaussians but labels ({src}) and frame 0 ({self.files[0].name}) "
                    f"have {self._n}",
                    where=where,
                )
            assert self._fixed_ids is not None, "one labelling for every frame"
            ids = self._fixed_ids
        return self._order(pf.gaussians, ids)

    def _check_counts(self, ids: np.ndarray, where: str) -> None:
        uniq, counts = np.unique(ids, return_counts=True)
        got = dict(zip(uniq.tolist(), counts.tolist()))
        want = {o.id: o.n_gaussians for o in self._objects}
        if got != want:
            diff = sorted(set(got) | set(want), key=lambda k: (got.get(k) == want.get(k), k))[0]
            raise UserError(
                f"object {diff} has {got.get(diff, 0)} Gaussians but {want.get(diff, 0)} in "
                f"frame 0 ({self.files[0].name}); every frame needs the same Gaussians per object",
                where=where,
            )

    @staticmethod
    def _order(g: Gaussians, ids: np.ndarray) -> Gaussians:
        order = np.argsort(ids, kind="stable")
        if (order == np.arange(order.size)).all():
            return g if np.array_equal(g.object_ids, ids) else g.with_(object_ids=ids)
        # One gather and one validation (with_ then take would validate twice).
        return Gaussians(g.means[order], g.quats[order], g.scales[order], g.opacities[order],
                         g.sh[order], np.asarray(ids)[order])  # fmt: skip

    def params(self) -> dict:
        files = self.files[: self.n_frames]
        total = sum(p.stat().st_size for p in files)
        full = total <= FULL_HASH_LIMIT
        out: dict[str, Any] = {
            "folder": str(self.folder.resolve()),
            "frames": [file_fingerprint(p, full=full) for p in files],
            "fps": self.fps,
            "up": self.up.tolist(),
            "front": self.front.tolist(),
        }
        if self.labels_path is not None:
            out["labels"] = file_fingerprint(self.labels_path)
        elif not self._per_frame_ids:
            out["cluster"] = {"k": self.cluster_objects, "seed": self.seed}
        cams = self.folder / "cameras.json"
        if cams.is_file():
            out["cameras"] = file_fingerprint(cams)
        return out

    def rig(self, width: int, height: int) -> list[Camera]:
        cams = self.folder / "cameras.json"
        if cams.is_file():
            return [c.with_size(width, height) for c in read_cameras_json(cams)]
        lo, hi = self.bounds()
        return arc_rig(lo, hi, width, height, up=self.up, front=self.front)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Union of the means' bounds over up to five frames spread over the video (reading
        every frame of a long sequence only for camera placement would be too slow)."""
        if self._bounds is None:
            spread = np.linspace(0, self.n_frames - 1, min(5, self.n_frames))
            picks = sorted({int(round(x)) for x in spread})
            los, his = [], []
            for i in picks:
                m = self.frame(i).means
                if m.shape[0]:
                    los.append(m.min(0))
                    his.append(m.max(0))
            lo = np.min(los, 0) if los else np.zeros(3)
            hi = np.max(his, 0) if his else np.zeros(3)
            self._bounds = (lo.astype(np.float64), hi.astype(np.float64))
        return self._bounds


# -- one PLY plus scripted motions -------------------------------------------------------
class PlyMotion(SceneSource):
    """One static PLY whose objects move by scripted rigid motions.

    ``labels``: a label/classifier file, a :class:`~vegasim.scene.labels.Labels`, or None (the
    PLY's ``object_id``, else k-means++ into ``cluster_objects``). ``motions``: the scenario's
    :class:`~vegasim.scenario_tables.MotionSpec` s; objects with a motion get role ``dynamic``. The
    video lasts ``round(duration_s * fps)`` frames (at least one); ``frames`` > 0 truncates."""

    def __init__(
        self,
        ply: str | Path,
        labels: str | Path | Labels | None = None,
        motions: Sequence[Any] = (),
        fps: float = 30.0,
        duration_s: float = 3.0,
        *,
        frames: int = 0,
        cluster_objects: int = 8,
        seed: int = 0,
        up: Sequence[float] = PLY_UP,
        front: Sequence[float] = PLY_FRONT,
        where: str | None = None,
    ) -> None:
        self.path = Path(ply)
        self.fps = float(fps)
        self.duration_s = float(duration_s)
        if not (self.fps > 0 and self.duration_s > 0):
            raise UserError("fps and duration_s must be positive", where=where)
        total = max(1, int(round(self.duration_s * self.fps)))
        self.n_frames = total if frames <= 0 else min(frames, total)
        self.name = self.path.stem
        self.up = _unit(up, "scene.up")
        self.front = _unit(front, "scene.front")
        self.cluster_objects = cluster_objects
        self.seed = seed
        self.specs = tuple(motions)

        pf = read_ply_file(self.path)
        if isinstance(labels, Labels):
            if labels.n != pf.n:
                raise UserError(f"{labels.n} labels for {pf.n} Gaussians", where=str(self.path))
            lab = labels
            self.labels_path = None
        else:
            lab = resolve_labels(pf, labels, cluster_objects=cluster_objects, seed=seed)
            self.labels_path = Path(labels) if labels else None
        self.labels = lab
        order = np.argsort(lab.ids, kind="stable")
        self._rest = pf.gaussians.with_(object_ids=lab.ids).take(order)
        self._slices = _object_slices(self._rest.object_ids)
        means = self._rest.means.astype(np.float64)
        lo = means.min(0) if means.size else np.zeros(3)
        hi = means.max(0) if means.size else np.zeros(3)
        centre = (lo + hi) / 2

        parsed: list[Motion] = []
        for i, spec in enumerate(self.specs):
            if int(spec.object) not in self._slices:
                ids = sorted(self._slices)
                raise UserError(
                    f"scene.motions[{i}].object: no object {spec.object} in {self.path.name} "
                    f"(objects: {', '.join(map(str, ids))})",
                    where=where,
                )
            parsed.append(parse_motion(spec, i, up=self.up, centre=centre, where=where))
        self.motions = tuple(parsed)
        self._by_object: dict[int, list[Motion]] = {}
        for m in parsed:
            self._by_object.setdefault(m.object, []).append(m)
        # Rest pivots of each moving object: centroid, and its lowest point along up.
        self._pivots: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._rest_box: dict[int, np.ndarray] = {}
        for oid in self._by_object:
            pts = means[self._slices[oid]]
            c = pts.mean(0)
            base = c + self.up * float(((pts - c) @ self.up).min())
            self._pivots[oid] = (c, base)
            olo, ohi = pts.min(0), pts.max(0)
            corners = np.array(np.meshgrid(*zip(olo, ohi), indexing="ij")).reshape(3, 8).T
            self._rest_box[oid] = corners  # [8, 3]
        self._objects = lab.object_infos(dynamic=set(self._by_object))
        log.info("%s: %d Gaussians, %d objects (labels: %s), %d moving, %d frames", self.name,
                 pf.n, len(self._objects), lab.source, len(self._by_object), self.n_frames)  # fmt: skip
        static = np.ones(means.shape[0], bool)
        for oid in self._by_object:
            static[self._slices[oid]] = False
        if static.any():
            self._static_lo, self._static_hi = means[static].min(0), means[static].max(0)
        else:  # everything moves: start from an empty box
            self._static_lo, self._static_hi = np.full(3, np.inf), np.full(3, -np.inf)
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None

    # -- SceneSource --
    @property
    def objects(self) -> tuple[ObjectInfo, ...]:
        return self._objects

    def object_transform(self, oid: int, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Object ``oid``'s rigid transform ``(R [3, 3], t [3])`` at frame ``index``."""
        if oid not in self._by_object:
            return np.eye(3), np.zeros(3)
        c, b = self._pivots[oid]
        return compose(self._by_object[oid], index / self.fps, c, b)

    def frame(self, index: int) -> Gaussians:
        self.check_index(index)
        if not self._by_object:
            return self._rest
        means = self._rest.means.copy()
        quats = self._rest.quats.copy()
        for oid in self._by_object:
            sl = self._slices[oid]
            rot, tr = self.object_transform(oid, index)
            means[sl], quats[sl] = apply_rigid(self._rest.means[sl], self._rest.quats[sl], rot, tr)
        return self._rest.with_(means=means, quats=quats)

    def params(self) -> dict:
        out: dict[str, Any] = {
            "ply": file_fingerprint(self.path),
            "motions": [
                {"object": int(s.object), "kind": s.kind, "params": dict(s.params or {})}
                for s in self.specs
            ],
            "fps": self.fps,
            "duration_s": self.duration_s,
            "n_frames": self.n_frames,
            "up": self.up.tolist(),
            "front": self.front.tolist(),
        }
        if self.labels_path is not None:
            out["labels"] = file_fingerprint(self.labels_path)
        else:
            out["labels"] = {
                "source": self.labels.source,
                "sha256": hashlib.sha256(self.labels.ids.tobytes()).hexdigest(),
            }
        return out

    def rig(self, width: int, height: int) -> list[Camera]:
        lo, hi = self.bounds()
        return arc_rig(lo, hi, width, height, up=self.up, front=self.front)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The rest bounds united with every frame's moved object boxes (each moving object's
        rest bounding box corners, transformed: exact for translations, conservative for
        rotations)."""
        if self._bounds is None:
            lo, hi = self._static_lo.copy(), self._static_hi.copy()
            for oid, corners in self._rest_box.items():
                for i in range(self.n_frames):
                    rot, tr = self.object_transform(oid, i)
                    moved = corners @ rot.T + tr
                    lo = np.minimum(lo, moved.min(0))
                    hi = np.maximum(hi, moved.max(0))
            self._bounds = (lo, hi)
        return self._bounds
