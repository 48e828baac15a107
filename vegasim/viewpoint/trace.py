"""Viewpoint traces: how the viewer's head (the 6DoF camera) moves over time.

A trace is a CSV with the header ``time_s,px,py,pz,qw,qx,qy,qz[,fov_deg]``: the camera centre
and its camera-to-world rotation quaternion (w, x, y, z) with the OpenCV camera axes of
:mod:`vegasim.camera` (x right, y down, z forward), optionally a horizontal field of view per
sample. Between samples positions are interpolated linearly and rotations by slerp; before
the first and after the last sample the pose is held (clamped).

A trace file is checked where it is read: finite numbers, times within ±1e6 s and strictly
increasing, positions within :data:`~vegasim.limits.MAX_COORD_M`, quaternions of length
1e-6..1e6 (normalised on load; a length of 1e-300 has no direction float64 can recover).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .. import limits as L
from ..camera import Camera
from ..errors import UserError

COLUMNS = ("time_s", "px", "py", "pz", "qw", "qx", "qy", "qz")
FOV_COLUMN = "fov_deg"
DEFAULT_RATE_HZ = 90.0


# -- rotations ----------------------------------------------------------------------------
def slerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions [4] (w, x, y, z) along the
    shorter arc; ``a`` in [0, 1]."""
    q0 = np.asarray(q0, np.float64)
    q1 = np.asarray(q1, np.float64)
    dot = float(q0 @ q1)
    if dot < 0:  # q and -q are the same rotation: take the short way round
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly equal: lerp is exact to float precision and avoids 0/0
        q = q0 + a * (q1 - q0)
    else:
        th = math.acos(min(dot, 1.0))
        q = (math.sin((1 - a) * th) * q0 + math.sin(a * th) * q1) / math.sin(th)
    return q / np.linalg.norm(q)


def look_rotation(
    forward: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0), roll_rad: float = 0.0
) -> np.ndarray:
    """Camera-to-world rotation [3, 3] looking along ``forward`` with world ``up`` (the
    convention of :meth:`Camera.look_at`), rolled by ``roll_rad`` about the view axis."""
    f = np.asarray(forward, np.float64)
    f = f / np.linalg.norm(f)
    right = np.cross(f, np.asarray(up, np.float64))
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("look_rotation: view direction is parallel to up")
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    if roll_rad:
        c, s = math.cos(roll_rad), math.sin(roll_rad)
        right, down = c * right + s * down, -s * right + c * down
    return np.stack([right, down, f], axis=1)


# -- the trace ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ViewpointTrace:
    """Timed camera poses (see the module docstring). Arrays are read-only."""

    times: np.ndarray  # [T] seconds, strictly increasing
    positions: np.ndarray  # [T, 3] camera centres, world
    quats: np.ndarray  # [T, 4] camera-to-world rotations (w, x, y, z), unit
    fovs: np.ndarray | None = None  # [T] horizontal FOV in degrees, or None
    source: str = ""  # where it came from (a file, a generator), for messages

    def __post_init__(self) -> None:
        t = np.asarray(self.times, np.float64).reshape(-1)
        p = np.asarray(self.positions, np.float64)
        q = np.asarray(self.quats, np.float64)
        n = t.shape[0]
        if n == 0:
            raise ValueError("a viewpoint trace needs at least one sample")
        if p.shape != (n, 3) or q.shape != (n, 4):
            raise ValueError(
                f"trace arrays: positions {p.shape}, quats {q.shape}, "
                f"expected ({n}, 3) and ({n}, 4)"
            )
        if n > 1 and not (np.diff(t) > 0).all():
            raise ValueError("trace times must be strictly increasing")
        norm = np.linalg.norm(q, axis=1, keepdims=True)
        if (norm <= 0).any():
            raise ValueError("trace quaternions must be non-zero")
        q = q / norm
        arrays = {"times": t, "positions": p, "quats": q}
        if self.fovs is not None:
            f = np.asarray(self.fovs, np.float64).reshape(-1)
            if f.shape != (n,):
                raise ValueError(f"trace fovs has shape {f.shape}, expected ({n},)")
            arrays["fovs"] = f
        for name, a in arrays.items():
            a = np.ascontiguousarray(a)
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    # -- sizes ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample."""
        return float(self.times[-1] - self.times[0])

    # -- sampling ------------------------------------------------------------------------
    def pose_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, float | None]:
        """(position [3], quaternion [4], fov_deg or None) at ``t_s``: linear in position
        and FOV, slerp in rotation, held before the first and after the last sample."""
        t = self.times
        if t_s <= t[0] or len(t) == 1:
            return self.positions[0].copy(), self.quats[0].copy(), self._fov(0)
        if t_s >= t[-1]:
            return self.positions[-1].copy(), self.quats[-1].copy(), self._fov(len(t) - 1)
        i = int(np.searchsorted(t, t_s, side="right")) - 1
        a = (t_s - t[i]) / (t[i + 1] - t[i])
        pos = self.positions[i] + a * (self.positions[i + 1] - self.positions[i])
        quat = slerp(self.quats[i], self.quats[i + 1], a)
        fov = (
            None
            if self.fovs is None
            else float(self.fovs[i] + a * (self.fovs[i + 1] - self.fovs[i]))
        )
        return pos, quat, fov

    def _fov(self, i: int) -> float | None:
        return None if self.fovs is None else float(self.fovs[i])

    def camera_at(self, t_s: float, width: int, height: int, fov_deg: float = 60.0) -> Camera:
        """The viewer's camera at ``t_s``; the trace's own FOV wins over ``fov_deg``."""
        pos, quat, fov = self.pose_at(t_s)
        return Camera.from_pose(
            pos,
            quat,
            width=width,
            height=height,
            fov_x_deg=fov if fov is not None else fov_deg,
            name=f"t={t_s:.4f}",
        )

    # -- files ---------------------------------------------------------------------------
    @staticmethod
    def from_csv(path: str | Path) -> ViewpointTrace:
        """Read a trace CSV; any problem is a one-line :class:`UserError` naming the file,
        the line and the column."""
        path = Path(path)
        where = str(path)
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise UserError("viewpoint trace not found", where=where) from None
        except IsADirectoryError:
            raise UserError("is a folder, expected a viewpoint trace CSV", where=where) from None
        except UnicodeDecodeError:
            raise UserError("not a text file (a viewpoint trace is CSV)", where=where) from None
        except OSError as e:
            raise UserError(
                f"cannot read viewpoint trace ({e.strerror or e})", where=where
            ) from None
        rows = [
            (k + 1, r)
            for k, r in enumerate(csv.reader(text.splitlines()))
            if r and any(c.strip() for c in r)
        ]
        if not rows:
            raise UserError(
                f"empty viewpoint trace (expected header {','.join(COLUMNS)})", where=where
            )
        line, raw_header = rows[0]
        header = [h.strip() for h in raw_header]
        with_fov = header == list(COLUMNS) + [FOV_COLUMN]
        if header != list(COLUMNS) and not with_fov:
            raise UserError(
                f"line {line}: header must be {','.join(COLUMNS)}[,{FOV_COLUMN}] "
                f"(got {','.join(header)})",
                where=where,
            )
        if len(rows) < 2:
            raise UserError("viewpoint trace has a header but no samples", where=where)
        data = np.empty((len(rows) - 1, len(header)))
        for k, (line, row) in enumerate(rows[1:]):
            if len(row) != len(header):
                raise UserError(
                    f"line {line}: expected {len(header)} columns, got {len(row)}", where=where
                )
            for j, cell in enumerate(row):
                try:
                    v = float(cell)
                except ValueError:
                    raise UserError(
                        f"line {line}, column {header[j]}: expected a number, got {cell.strip()!r}",
                        where=where,
                    ) from None
                if not math.isfinite(v):
                    raise UserError(
                        f"line {line}, column {header[j]}: not finite ({cell.strip()})", where=where
                    )
                data[k, j] = v
            if k and data[k, 0] <= data[k - 1, 0]:
                raise UserError(
                    f"line {line}, column time_s: times must be strictly "
                    f"increasing ({data[k, 0]:g} after {data[k - 1, 0]:g})",
                    where=where,
                )
            if not abs(data[k, 0]) <= L.MAX_TRACE_TIME_S:
                raise UserError(
                    f"line {line}, column time_s: {data[k, 0]:g} is beyond "
                    f"±{L.MAX_TRACE_TIME_S:g} s",
                    where=where,
                )
            if np.abs(data[k, 1:4]).max() > L.MAX_COORD_M:
                raise UserError(
                    f"line {line}, columns px..pz: a position beyond ±{L.MAX_COORD_M:g} m",
                    where=where,
                )
            if not np.any(data[k, 4:8]):
                raise UserError(f"line {line}, columns qw..qz: zero quaternion", where=where)
            qlen = math.hypot(*data[k, 4:8])
            if not 1e-6 <= qlen <= 1e6:
                raise UserError(
                    f"line {line}, columns qw..qz: quaternion length {qlen:.3g} "
                    "(expected about 1; 1e-6..1e6 is accepted and normalised)",
                    where=where,
                )
            if with_fov and not 1.0 < data[k, 8] < 179.0:
                raise UserError(
                    f"line {line}, column {FOV_COLUMN}: expected 1 < fov < 179 "
                    f"degrees (got {data[k, 8]:g})",
                    where=where,
                )
        return ViewpointTrace(
            data[:, 0], data[:, 1:4], data[:, 4:8], data[:, 8] if with_fov else None, source=where
        )

    def to_csv(self, path: str | Path) -> None:
        """Write the trace as CSV (9 significant digits: lossless for what generators make
        and for float32 poses)."""
        cols = list(COLUMNS) + ([FOV_COLUMN] if self.fovs is not None else [])
        lines = [",".join(cols)]
        for i in range(len(self)):
            vals = [self.times[i], *self.positions[i], *self.quats[i]]
            if self.fovs is not None:
                vals.append(self.fovs[i])
            lines.append(",".join(f"{v:.9g}" for v in vals))
        Path(path).write_text("\n".join(lines) + "\n")
