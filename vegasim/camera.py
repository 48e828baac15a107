"""Pinhole cameras with the conventions of the original 3DGS code.

- World-to-camera follows OpenCV axes: x right, y down, z forward (into the scene).
- ``rotation`` is camera-to-world (its columns are the camera axes in world coordinates) and
  ``position`` is the camera centre, exactly as 3DGS's ``cameras.json`` stores them.
- The principal point is the image centre: a view-space point ``(x, y, z)`` lands at
  ``u = fx·x/z + W/2``, ``v = fy·y/z + H/2`` in continuous pixel coordinates where pixel ``i``
  covers ``[i, i+1)``; the 3DGS rasterizer evaluates pixel ``i`` at ``i`` with means shifted
  by ``-0.5``, which is the same thing.

A ``cameras.json`` is checked where it is read (:func:`read_cameras_json`): whole positive
image sizes within :data:`~vegasim.limits.MAX_IMAGE_SIDE` whose render fits in memory,
finite positive focal lengths giving a field of view of 0.01..179 degrees, finite positions
within :data:`~vegasim.limits.MAX_COORD_M` and proper rotation matrices, each error one line
naming the file, the entry and the key.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import limits as L
from .errors import UserError


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera (see the module docstring for conventions)."""

    width: int
    height: int
    fx: float
    fy: float
    rotation: np.ndarray  # [3, 3] camera-to-world
    position: np.ndarray  # [3] camera centre, world
    znear: float = 0.01
    zfar: float = 100.0
    name: str = ""

    def __post_init__(self) -> None:
        r = np.asarray(self.rotation, np.float64).reshape(3, 3)
        p = np.asarray(self.position, np.float64).reshape(3)
        # On the 12 numbers as Python floats: a player builds a camera every frame, and these
        # checks through numpy cost more than the rest of its construction.
        rl = r.ravel().tolist()
        if not all(map(math.isfinite, rl + p.tolist())):
            raise ValueError("camera rotation and position must be finite")
        if not _proper_rotation(rl):
            raise ValueError("camera rotation must be a proper rotation matrix")
        if self.width <= 0 or self.height <= 0 or not (self.fx > 0 and self.fy > 0):
            raise ValueError("camera width, height, fx and fy must be positive")
        if not (math.isfinite(self.fx) and math.isfinite(self.fy)):
            raise ValueError("camera fx and fy must be finite")
        r.flags.writeable = False
        p.flags.writeable = False
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "position", p)

    # -- constructors --------------------------------------------------------------------
    @staticmethod
    def look_at(
        eye: ArrayLike,
        target: ArrayLike,
        *,
        width: int,
        height: int,
        fov_x_deg: float = 60.0,
        up: ArrayLike = (0.0, 1.0, 0.0),
        name: str = "",
    ) -> Camera:
        """A camera at ``eye`` looking at ``target``; ``up`` is world up. vegasim's synthetic
        scenes are y-up (the default); COLMAP-trained 3DGS scenes are often y-down: pass
        ``up=(0, -1, 0)`` for those."""
        eye_ = np.asarray(eye, np.float64)
        fwd = np.asarray(target, np.float64) - eye_
        fwd /= np.linalg.norm(fwd)
        upv = np.asarray(up, np.float64)
        right = np.cross(fwd, upv)  # camera x: fwd × up (OpenCV: x right, y down)
        if np.linalg.norm(right) < 1e-9:
            raise ValueError("look_at: view direction is parallel to up")
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        rot = np.stack([right, down, fwd], axis=1)
        fx = 0.5 * width / math.tan(math.radians(fov_x_deg) / 2)
        return Camera(width, height, fx, fx, rot, eye_, name=name)

    @staticmethod
    def from_pose(
        position: ArrayLike,
        quat_wxyz: ArrayLike,
        *,
        width: int,
        height: int,
        fov_x_deg: float = 60.0,
        name: str = "",
    ) -> Camera:
        """A camera from a centre and a camera-to-world rotation quaternion (w, x, y, z)."""
        fx = 0.5 * width / math.tan(math.radians(fov_x_deg) / 2)
        return Camera(
            width, height, fx, fx, quat_to_rotmat(quat_wxyz), np.asarray(position), name=name
        )

    # -- derived -------------------------------------------------------------------------
    @property
    def world_to_view(self) -> np.ndarray:
        """4x4 world-to-camera matrix (float64)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.T
        m[:3, 3] = -self.rotation.T @ self.position
        return m

    @property
    def fov_x(self) -> float:
        """Horizontal field of view in radians."""
        return 2 * math.atan(self.width / (2 * self.fx))

    @property
    def fov_y(self) -> float:
        """Vertical field of view in radians."""
        return 2 * math.atan(self.height / (2 * self.fy))

    @property
    def forward(self) -> np.ndarray:
        """Viewing direction in world space (unit)."""
        return self.rotation[:, 2]

    def to_view(self, points: np.ndarray) -> np.ndarray:
        """World points [N, 3] -> view space [N, 3]."""
        return (np.asarray(points, np.float64) - self.position) @ self.rotation

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points [N, 3] -> continuous pixel coordinates [N, 2] and depth, as [N, 3]."""
        v = self.to_view(points)
        z = v[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * v[:, 0] / z + self.width / 2
            w = self.fy * v[:, 1] / z + self.height / 2
        return np.stack([u, w, z], axis=1)

    def frustum_planes(self) -> np.ndarray:
        """The six frustum planes [6, 4] in world space as ``(n, d)`` with inward unit
        normals: a point ``x`` is inside when ``n·x + d >= 0`` for every plane. Order:
        near, far, left, right, top, bottom."""
        nv = _view_normals(self.width / (2 * self.fx), self.height / (2 * self.fy))
        dv = np.zeros(6)
        dv[0] = -self.znear
        dv[1] = self.zfar
        nw = nv @ self.rotation.T  # rotate normals to world
        dw = dv - nw @ self.position
        return np.concatenate([nw, dw[:, None]], axis=1)

    def with_size(self, width: int, height: int) -> Camera:
        """The same pose and field of view at another resolution."""
        sx, sy = width / self.width, height / self.height
        return Camera(
            width,
            height,
            self.fx * sx,
            self.fy * sy,
            self.rotation,
            self.position,
            self.znear,
            self.zfar,
            self.name,
        )


@functools.lru_cache(maxsize=64)
def _view_normals(tx: float, ty: float) -> np.ndarray:
    """The frustum's inward unit normals [6, 3] in view space for half-extents ``tx``, ``ty``
    (near, far, left, right, top, bottom); read-only, shared by every camera of that field of
    view."""
    nv = np.array(
        [[0, 0, 1], [0, 0, -1], [1, 0, tx], [-1, 0, tx], [0, 1, ty], [0, -1, ty]],
        dtype=np.float64,
    )
    nv /= np.linalg.norm(nv, axis=1, keepdims=True)
    nv.flags.writeable = False
    return nv


def _proper_rotation(r: list[float]) -> bool:
    """Whether the row-major 3x3 ``r`` is a rotation to 1e-3: RᵀR = I entrywise and
    det R = 1."""
    a, b, c, d, e, f, g, h, i = r
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if abs(det - 1.0) > 1e-3:
        return False
    cols = ((a, d, g), (b, e, h), (c, f, i))
    for j in range(3):
        for k in range(j, 3):
            dot = sum(x * y for x, y in zip(cols[j], cols[k], strict=True))
            if abs(dot - (j == k)) > 1e-3:
                return False
    return True


def quat_to_rotmat(q: ArrayLike) -> np.ndarray:
    """Unit quaternion (w, x, y, z) -> 3x3 rotation matrix (float64)."""
    # Python floats: the same double arithmetic as numpy's scalars, without their overhead.
    w, x, y, z = (np.asarray(q, np.float64) / np.linalg.norm(q)).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotmat_to_quat(r: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix -> unit quaternion (w, x, y, z) with w >= 0."""
    r = np.asarray(r, np.float64)
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    qa = np.asarray(q)
    qa /= np.linalg.norm(qa)
    return qa if qa[0] >= 0 else -qa


# -- cameras.json ------------------------------------------------------------------------
def read_cameras_json(path: str | Path) -> list[Camera]:
    """Read a 3DGS ``cameras.json``; any deviation from the format is a :class:`UserError`
    naming the file and the entry."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError("file not found", where=str(path)) from None
    except IsADirectoryError:
        raise UserError("is a folder, not a cameras.json file", where=str(path)) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"not JSON ({e})", where=str(path)) from None
    except (OSError, RecursionError) as e:
        raise UserError(
            f"cannot read ({getattr(e, 'strerror', None) or e})", where=str(path)
        ) from None
    if not isinstance(data, list):
        raise UserError("expected a list of camera objects (3DGS cameras.json)", where=str(path))
    if not data:
        raise UserError(
            "no cameras (an empty list; a rig needs at least one camera)", where=str(path)
        )
    cams = []
    for i, c in enumerate(data):
        where = f"{path}[{i}]"
        if not isinstance(c, dict):
            raise UserError("expected a camera object", where=where)
        missing = [k for k in ("width", "height", "position", "rotation", "fx", "fy") if k not in c]
        if missing:
            raise UserError(f"missing key(s) {', '.join(missing)}", where=where)
        w, h = _size(c["width"], "width", where), _size(c["height"], "height", where)
        why = L.check_image_size(w, h)
        if why:
            raise UserError(why, where=where)
        fx, fy = _number(c["fx"], "fx", where), _number(c["fy"], "fy", where)
        for key, f, side in (("fx", fx, w), ("fy", fy, h)):
            fov = math.degrees(2 * math.atan(side / (2 * f))) if f > 0 else 180.0
            if not (f > 0 and L.MIN_FOV_DEG <= fov <= L.MAX_FOV_DEG):
                raise UserError(
                    f"{key}: {f:g} px gives a {fov:.4g} degree field of view over {side} px "
                    f"(expected {L.MIN_FOV_DEG:g}..{L.MAX_FOV_DEG:g})",
                    where=where,
                )
        rot = _matrix(c["rotation"], (3, 3), "rotation", where)
        pos = _matrix(c["position"], (3,), "position", where)
        if np.abs(pos).max() > L.MAX_COORD_M:
            raise UserError(f"position: beyond ±{L.MAX_COORD_M:g} m", where=where)
        try:
            cams.append(Camera(w, h, fx, fy, rot, pos, name=str(c.get("img_name", i))))
        except (TypeError, ValueError) as e:
            raise UserError(f"bad camera ({e})", where=where) from None
    return cams


def _number(v: object, key: str, where: str) -> float:
    """A finite JSON number (not a bool, not a string)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise UserError(f"{key}: expected a finite number, got {v!r}"[:300], where=where)
    return float(v)


def _size(v: object, key: str, where: str) -> int:
    """A whole number of pixels, 1..MAX_IMAGE_SIDE (2000.0 is accepted as 2000)."""
    f = _number(v, key, where)
    if not (1 <= f <= L.MAX_IMAGE_SIDE and f == int(f)):
        raise UserError(
            f"{key}: expected a whole number of pixels 1..{L.MAX_IMAGE_SIDE}, got {v!r}",
            where=where,
        )
    return int(f)


def _matrix(v: object, shape: tuple[int, ...], key: str, where: str) -> np.ndarray:
    """A nested JSON list of finite numbers of ``shape``."""
    try:
        a = np.asarray(v, np.float64)
    except (TypeError, ValueError, OverflowError):
        a = None
    if a is None or a.shape != shape or not np.isfinite(a).all():
        raise UserError(
            f"{key}: expected {'x'.join(map(str, shape))} finite numbers, got {v!r}"[:300],
            where=where,
        )
    return a


def write_cameras_json(path: str | Path, cameras: Sequence[Camera]) -> None:
    """Write cameras in the 3DGS ``cameras.json`` layout."""
    out = [
        {
            "id": i,
            "img_name": c.name or f"{i:05d}",
            "width": c.width,
            "height": c.height,
            "position": c.position.tolist(),
            "rotation": c.rotation.tolist(),
            "fy": c.fy,
            "fx": c.fx,
        }
        for i, c in enumerate(cameras)
    ]
    Path(path).write_text(json.dumps(out, indent=1))
