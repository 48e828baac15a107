"""One shown frame in 3D, and an animation over a range of frames (pyvista, offscreen).

What a frame shows:

* the frame's Gaussians as a point cloud in their base colour (SH degree 0);
* each object's bounding box, coloured by what the player did with it that frame (the
  colours of :mod:`vegasim.report.style`: computed on CPU / GPU, reused, not drawn yet,
  culled) and labelled with its id, name and Eq. 8 priority;
* the viewer's camera as a frustum and its trajectory over the frames shown so far;
* a caption with the frame's latency against the deadline.

The overview camera looks at the scene from above and behind the viewer's mean position, far
enough out to hold the scene and the whole trajectory, and stays fixed over an animation.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..report.style import STATE_COLOURS, STATE_LABELS, STATE_ORDER
from .headless import pyvista
from .runview import FrameState, RunView

# On a white background the report's light grey (reused) and white (culled) would vanish:
# reused boxes are a darker grey, culled ones a light grey with thin lines (out of view anyway).
BOX_COLOURS = {**STATE_COLOURS, "reuse": "#7F7F7F", "culled": "#C4C4C4"}


def frustum_lines(cam: Any, depth: float) -> np.ndarray:
    """Segments [16, 3] of the camera's frustum cut at ``depth`` (apex to the four corners,
    and the rectangle at ``depth``)."""
    tx, ty = cam.width / (2 * cam.fx), cam.height / (2 * cam.fy)
    corners_v = np.array([[-tx, -ty, 1], [tx, -ty, 1], [tx, ty, 1], [-tx, ty, 1]]) * depth
    corners = corners_v @ cam.rotation.T + cam.position
    segs = []
    for c in corners:
        segs += [cam.position, c]
    for i in range(4):
        segs += [corners[i], corners[(i + 1) % 4]]
    return np.asarray(segs)


def overview_camera(
    view: RunView, extent: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, focal point, view up) of the fixed overview camera (see the module docstring)."""
    lo, hi = extent
    centre = (lo + hi) / 2
    up = (
        np.array([0.0, 1.0, 0.0])
        if view.scenario.scene.source == "preset"
        else -np.asarray(view.scenario.scene.up, float)
    )
    up = up / np.linalg.norm(up)
    first = view.camera(view.frame_ids()[0])
    back = first.position - centre
    back = back - up * (back @ up)
    if np.linalg.norm(back) < 1e-6:
        back = np.array([0.0, 0.0, 1.0])
    back /= np.linalg.norm(back)
    size = float(np.linalg.norm(hi - lo))
    pos = centre + back * size * 0.95 + up * size * 0.75
    return pos, centre, up


class FrameRenderer:
    """Draws frames of one run; keeps one offscreen plotter so an animation stays fast."""

    def __init__(
        self, view: RunView, size: tuple[int, int] = (1280, 720), max_points: int = 200_000
    ) -> None:
        self.view, self.size, self.max_points = view, size, max_points
        self.pv = pyvista()
        self.names = view.object_names()
        self._camera: tuple | None = None
        self._labels: list[tuple[Any, str]] = []
        self._plotter: Any = None

    def _extent(self, st: FrameState) -> tuple[np.ndarray, np.ndarray]:
        pts = [st.points.min(axis=0), st.points.max(axis=0)] if len(st.points) else []
        cams = [self.view.camera(k).position for k in self.view.frame_ids()]
        allp = np.vstack(pts + cams)
        return allp.min(axis=0), allp.max(axis=0)

    def draw(self, st: FrameState) -> Any:
        """A plotter holding frame ``st`` (the same plotter, cleared, on every call)."""
        pv = self.pv
        if self._plotter is None:
            self._plotter = pv.Plotter(off_screen=True, window_size=list(self.size))
        p = self._plotter
        p.clear()
        p.set_background("white")
        if len(st.points):
            cloud = pv.PolyData(st.points)
            cloud["rgb"] = st.colours
            p.add_mesh(
                cloud,
                scalars="rgb",
                rgb=True,
                point_size=2.0,
                render_points_as_spheres=False,
                show_scalar_bar=False,
            )
        label_pts, labels = [], []
        for oid, (lo, hi) in sorted(st.boxes.items()):
            s = st.states.get(oid, "culled")
            box = pv.Box(bounds=(lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])).outline()
            p.add_mesh(
                box,
                color=BOX_COLOURS.get(s, "#999999"),
                line_width={"cpu": 3.5, "gpu": 3.5, "culled": 1.2}.get(s, 2.2),
            )
            pr = st.prio.get(oid)
            name = self.names.get(oid, "")
            labels.append(
                f"{oid} {name}".strip() + (f"  prio {pr:.2f}" if pr is not None else "  culled")
            )
            label_pts.append(
                [(lo[0] + hi[0]) / 2, hi[1], (lo[2] + hi[2]) / 2]
            )  # top centre of the box
        # Labels are drawn in 2D after the render (:func:`draw_labels`): VTK's label mapper drops
        # labels that overlap, which hid exactly the small moving objects (ball, flame).
        self._labels = list(zip(label_pts, labels))
        extent = self._extent(st)
        size = float(np.linalg.norm(extent[1] - extent[0]))
        seg = frustum_lines(st.camera, depth=0.18 * size)
        p.add_mesh(pv.line_segments_from_points(seg), color="black", line_width=2.5)
        if len(st.trajectory) >= 2:
            p.add_mesh(pv.lines_from_points(st.trajectory), color="#0072B2", line_width=3)
        p.add_mesh(
            pv.PolyData(st.camera.position[None]),
            color="black",
            point_size=10,
            render_points_as_spheres=True,
        )
        r = st.record
        period = 1e3 / float(self.view.run.summary.get("target_fps") or 30)
        met = bool(r["deadline_met"])
        run = self.view.run
        p.add_text(
            f"{run.policy} on {run.device} ({run.config}): frame {st.frame}, video frame {st.video_frame}\n"
            f"latency {float(r['latency_ms']):.1f} ms, deadline {period:.1f} ms: {'met' if met else 'MISSED'};"
            f"  {int(r['objects_cpu'])} CPU, {int(r['objects_gpu'])} GPU, {int(r['objects_reused'])} reused, "
            f"{int(r['objects_culled'])} culled",
            position="upper_left",
            font_size=11,
            color="black",
        )
        if self._camera is None:
            pos, focal, up = overview_camera(self.view, extent)
            p.camera_position = [tuple(pos), tuple(focal), tuple(up)]
            p.reset_camera(
                bounds=(
                    extent[0][0],
                    extent[1][0],
                    extent[0][1],
                    extent[1][1],
                    extent[0][2],
                    extent[1][2],
                )
            )
            p.camera.zoom(1.15)
            self._camera = p.camera_position
        else:
            p.camera_position = self._camera
        return p

    def image(self, frame: int) -> np.ndarray:
        """Frame ``frame`` as an RGB array [H, W, 3] uint8, with the legend."""
        p = self.draw(self.view.state(frame, self.max_points))
        img = np.asarray(p.screenshot(return_img=True))
        anchors = []
        ren = p.renderer
        for pt, text in self._labels:
            ren.SetWorldPoint(float(pt[0]), float(pt[1]), float(pt[2]), 1.0)
            ren.WorldToDisplay()
            x, y, z = ren.GetDisplayPoint()
            if 0.0 <= z <= 1.0:  # in front of the overview camera
                anchors.append(
                    (
                        x * img.shape[1] / self.size[0],
                        img.shape[0] - y * img.shape[0] / self.size[1],
                        text,
                    )
                )
        return draw_legend(draw_labels(img, anchors))

    def close(self) -> None:
        if self._plotter is not None:
            self._plotter.close()
            self._plotter = None


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one fixed size
        return ImageFont.load_default()


def draw_labels(img: np.ndarray, anchors: Sequence[tuple[float, float, str]]) -> np.ndarray:
    """Object labels at their anchors (pixel x, y), moved up until none overlaps another, with
    a leader line where a label had to move."""
    from PIL import Image, ImageDraw

    h, w = img.shape[:2]
    font = _font(max(11, h // 50))
    im = Image.fromarray(np.ascontiguousarray(img[..., :3]))
    d = ImageDraw.Draw(im)
    placed: list[tuple[float, float, float, float]] = []
    pad = 3
    for ax, ay, text in sorted(anchors, key=lambda a: -a[1]):  # lowest on screen first
        tw = d.textlength(text, font=font)
        th = font.size if hasattr(font, "size") else 11
        x0 = min(max(2.0, ax - tw / 2 - pad), w - tw - 2 * pad - 2)
        y0 = ay - th - 2 * pad - 4
        box = [x0, y0, x0 + tw + 2 * pad, y0 + th + 2 * pad]
        while (
            any(
                not (box[2] < b[0] or box[0] > b[2] or box[3] < b[1] or box[1] > b[3])
                for b in placed
            )
            and box[1] > 0
        ):
            box[1] -= th / 2
            box[3] -= th / 2
        if box[3] < ay - th - 2 * pad - 3:
            d.line([(ax, ay), ((box[0] + box[2]) / 2, box[3])], fill="#333333", width=1)
        d.rectangle(box, fill="#FFFFFFD0", outline="#999999")
        d.text((box[0] + pad, box[1] + pad), text, fill="black", font=font)
        placed.append(tuple(box))
    return np.asarray(im)


def draw_legend(img: np.ndarray) -> np.ndarray:
    """The legend in the lower right corner: coloured swatches, black text (VTK's legend
    colours the text like the swatch, which makes the light greys unreadable)."""
    from PIL import Image, ImageDraw

    entries = [(STATE_LABELS[s], BOX_COLOURS[s]) for s in STATE_ORDER] + [
        ("viewer trajectory", "#0072B2"),
        ("viewer camera (frustum)", "#000000"),
    ]
    h, w = img.shape[:2]
    size = max(11, h // 42)
    font = _font(size)
    im = Image.fromarray(np.ascontiguousarray(img[..., :3]))
    d = ImageDraw.Draw(im)
    line = int(size * 1.45)
    tw = max(d.textlength(t, font=font) for t, _ in entries)
    bw, bh = int(tw + size * 2.6), line * len(entries) + size
    x0, y0 = w - bw - 8, h - bh - 8
    d.rectangle([x0, y0, x0 + bw, y0 + bh], fill="white", outline="#888888")
    for i, (text, colour) in enumerate(entries):
        y = y0 + size // 2 + i * line
        d.rectangle(
            [x0 + size // 2, y + 2, x0 + size // 2 + size, y + size], fill=colour, outline="#444444"
        )
        d.text((x0 + size * 2, y), text, fill="black", font=font)
    return np.asarray(im)


def render_frame(
    run_dir: str | Path, frame: int | None, out: str | Path, size: tuple[int, int] = (1280, 720)
) -> Path:
    """Write shown frame ``frame`` (None: the worst missed frame, else the middle one) as a PNG."""
    from PIL import Image

    view = RunView(run_dir)
    k = pick_frame(view) if frame is None else view.check_frame(frame)
    r = FrameRenderer(view, size)
    try:
        img = r.image(k)
    finally:
        r.close()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(out)
    return out


def pick_frame(view: RunView) -> int:
    """The frame a bare ``vegasim viz RUN`` shows: the slowest missed frame, else the middle one."""
    f = view.frames
    missed = f[~f["deadline_met"].astype(bool)]
    if len(missed):
        return int(missed.loc[missed["latency_ms"].idxmax(), "frame"])
    return int(f.index[len(f) // 2])


def animate(
    run_dir: str | Path,
    out: str | Path,
    frames: Sequence[int] | None = None,
    size: tuple[int, int] = (960, 540),
    fps: float = 10.0,
    progress: Any = None,
) -> Path:
    """Write an animation of ``frames`` (default: every shown frame) to ``out`` (.mp4 through
    imageio-ffmpeg's bundled ffmpeg, or .gif)."""
    import imageio.v2 as imageio

    from ..errors import UserError

    out = Path(out)
    ext = out.suffix.lower()
    if ext not in (".mp4", ".gif"):
        raise UserError("expected a .mp4 or .gif file name", where="--animate")
    view = RunView(run_dir)
    ks = [view.check_frame(k) for k in frames] if frames else view.frame_ids()
    out.parent.mkdir(parents=True, exist_ok=True)
    r = FrameRenderer(view, size, max_points=120_000)
    if ext == ".mp4":
        writer = imageio.get_writer(
            out, fps=fps, codec="libx264", quality=7, macro_block_size=2, ffmpeg_log_level="error"
        )
    else:
        writer = imageio.get_writer(out, mode="I", duration=1.0 / fps, loop=0)
    try:
        for k in ks:
            writer.append_data(r.image(k))
            if progress is not None:
                progress(1)
    finally:
        writer.close()
        r.close()
    return out
