"""Static props and room shells, as lists of parts in each prop's own frame.

Every builder returns parts for a prop standing on y = 0 at the origin, its front facing
+z; the preset places it in the world (``ObjectSpec.pos``/``rot``). Sizes are in metres and
follow ordinary furniture (a table top at 0.75 m, a counter at 0.9 m, chairs' seats at
0.45 m), so that the Neu3D-like camera rig sees the proportions of a real kitchen.
"""

from __future__ import annotations

import math

import numpy as np

from .objects import Part
from .surfaces import Box, Rect, cone, cylinder, disk, sphere, torus
from .textures import (
    Material,
    fabric,
    gradient,
    lines,
    matte,
    panels,
    solid,
    steel,
    value_noise,
    wood,
)
from .xform import rot_x

# Rotations taking a Rect's local +z normal to a world direction.
FACING_UP = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)
FACING_DOWN = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
FACING_X = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)
FACING_NEG_X = np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float)
FACING_Z = np.eye(3)
FACING_NEG_Z = np.array([[-1, 0, 0], [0, 1, 0], [0, 0, -1]], float)

# How far a decal (a backsplash, a door, a window pane) stands off the wall behind it: more
# than 3 σ of a wall Gaussian's thickness along the normal, so the wall never shows through.
DECAL_GAP = 0.03

WOOD = Material(wood(), gloss=0.08)
DARK_WOOD = Material(wood((0.42, 0.27, 0.15), (0.24, 0.14, 0.07)), gloss=0.10)


def granite(rgb=(0.30, 0.29, 0.28)) -> Material:
    """A speckled stone worktop."""
    return Material(solid(rgb, 0.35, 90.0), gloss=0.22, shininess=10)


# -- the room -----------------------------------------------------------------------------
def floor(w: float, d: float, material: Material) -> list[Part]:
    """A floor ``w`` (x) by ``d`` (z) centred at the origin."""
    return [Part(Rect(w, d), material, rot=FACING_UP)]


def ceiling(w: float, d: float, h: float, material: Material) -> list[Part]:
    return [Part(Rect(w, d), material, (0, h, 0), rot=FACING_DOWN)]


def walls(
    w: float,
    d: float,
    h: float,
    material: Material,
    *,
    backsplash: Material | None = None,
    splash_y: tuple[float, float] = (0.9, 1.5),
) -> list[Part]:
    """Four walls around a ``w`` × ``d`` room centred at the origin, facing inwards; an
    optional tiled band on the back wall (a kitchen's backsplash)."""
    parts = [
        Part(Rect(w, h), material, (0, h / 2, -d / 2), rot=FACING_Z),
        Part(Rect(w, h), material, (0, h / 2, d / 2), rot=FACING_NEG_Z),
        Part(Rect(d, h), material, (-w / 2, h / 2, 0), rot=FACING_X),
        Part(Rect(d, h), material, (w / 2, h / 2, 0), rot=FACING_NEG_X),
    ]
    if backsplash is not None:
        y0, y1 = splash_y
        parts.append(
            Part(
                Rect(w, y1 - y0),
                backsplash,
                (0, (y0 + y1) / 2, -d / 2 + DECAL_GAP),
                rot=FACING_Z,
                weight=1.5,
            )
        )
    return parts


def window(w: float, h: float, *, frame_rgb=(0.92, 0.92, 0.90)) -> list[Part]:
    """A window facing +z: a bright sky pane (emissive) in a frame with a cross bar."""
    sky = Material(
        gradient((0.85, 0.90, 0.95), (0.55, 0.72, 0.95), -h / 2, h / 2, 0.04),
        gloss=0.0,
        emissive=True,
    )
    fr = matte(frame_rgb, 0.02)
    t = 0.06
    parts = [Part(Rect(w, h), sky, (0, 0, 0.0))]
    for y in (-h / 2, h / 2):
        parts.append(Part(Box((w + 2 * t, t, 0.08)), fr, (0, y, 0.02)))
    for x in (-w / 2, w / 2):
        parts.append(Part(Box((t, h, 0.08)), fr, (x, 0, 0.02)))
    parts.append(Part(Box((w, 0.04, 0.05)), fr, (0, 0, 0.02)))
    parts.append(Part(Box((0.04, h, 0.05)), fr, (0, 0, 0.02)))
    return parts


# -- furniture ----------------------------------------------------------------------------
def table(w: float = 1.4, d: float = 0.8, h: float = 0.75, material: Material = WOOD) -> list[Part]:
    """A four-legged table."""
    parts = [Part(Box((w, 0.04, d)), material, (0, h - 0.02, 0), weight=1.3)]
    for sx in (-1, 1):
        for sz in (-1, 1):
            parts.append(
                Part(
                    Box((0.06, h - 0.04, 0.06), skip=("-y", "+y")),
                    material,
                    (sx * (w / 2 - 0.08), (h - 0.04) / 2, sz * (d / 2 - 0.08)),
                )
            )
    parts.append(Part(Box((w - 0.2, 0.08, 0.02)), material, (0, h - 0.08, d / 2 - 0.09)))
    parts.append(Part(Box((w - 0.2, 0.08, 0.02)), material, (0, h - 0.08, -d / 2 + 0.09)))
    return parts


def chair(material: Material = DARK_WOOD, cushion: Material | None = None) -> list[Part]:
    """A chair facing +z (the sitter looks +z), seat at 0.45 m."""
    seat = cushion or material
    parts = [Part(Box((0.44, 0.05, 0.42)), seat, (0, 0.45, 0))]
    for sx in (-1, 1):
        for sz in (-1, 1):
            parts.append(
                Part(Box((0.04, 0.43, 0.04), skip=("-y",)), material, (sx * 0.19, 0.215, sz * 0.18))
            )
        parts.append(Part(Box((0.04, 0.48, 0.04)), material, (sx * 0.19, 0.71, -0.19)))
    for y in (0.62, 0.76, 0.90):
        parts.append(Part(Box((0.38, 0.06, 0.025)), material, (0, y, -0.19)))
    return parts


def cabinet(
    w: float, h: float, d: float, body: Material, *, top: Material | None = None, doors: float = 0.6
) -> list[Part]:
    """A cabinet block (base counter or wall unit) with door seams, handles and a top."""
    front = Material(panels(_base_rgb(body), (0.25, 0.24, 0.22), doors, 0.008), gloss=body.gloss)
    parts = [
        Part(Box((w, h, d), skip=("-y", "+z", "-z")), body, (0, h / 2, 0)),
        Part(Rect(w, h), front, (0, h / 2, d / 2), weight=1.2),
        Part(Rect(w, h), body, (0, h / 2, -d / 2), rot=FACING_NEG_Z, weight=0.3),
    ]
    n_doors = max(1, round(w / doors))
    hm = steel((0.6, 0.6, 0.62))
    for i in range(n_doors):
        x = -w / 2 + (i + 0.5) * w / n_doors
        parts.append(
            Part(
                Box((0.12, 0.018, 0.025)),
                hm,
                (x, h - 0.1 if h < 1.2 else h * 0.55, d / 2 + 0.015),
                weight=2,
            )
        )
    if top is not None:
        parts.append(
            Part(Box((w + 0.04, 0.04, d + 0.04), skip=("-y",)), top, (0, h + 0.02, 0), weight=1.4)
        )
    return parts


def _base_rgb(m: Material) -> tuple[float, float, float]:
    rgb = m.albedo(np.zeros((1, 3)), np.zeros((1, 2)), 0)[0]
    return float(rgb[0]), float(rgb[1]), float(rgb[2])


def fridge(w: float = 0.8, h: float = 1.85, d: float = 0.7) -> list[Part]:
    """A steel fridge-freezer with two doors and bar handles."""
    body = steel((0.78, 0.79, 0.80))
    parts = [Part(Box((w, h, d), skip=("-y",)), body, (0, h / 2, 0))]
    parts.append(Part(Box((w - 0.02, 0.01, 0.01)), matte((0.2, 0.2, 0.2)), (0, 1.2, d / 2 + 0.004)))
    for y0, y1 in ((0.3, 1.0), (1.35, 1.75)):
        parts.append(
            Part(
                cylinder(0.015, y1 - y0),
                steel((0.85, 0.85, 0.86)),
                (w / 2 - 0.08, y0, d / 2 + 0.05),
                weight=2,
            )
        )
    return parts


def hob(w: float = 0.6, d: float = 0.5) -> list[Part]:
    """A glass hob with four burner rings (sits on a worktop)."""
    glass = Material(solid((0.04, 0.04, 0.05), 0.02), gloss=0.45, shininess=12)
    ring = Material(solid((0.25, 0.22, 0.2), 0.05), gloss=0.2)
    parts = [Part(Box((w, 0.012, d), skip=("-y",)), glass, (0, 0.006, 0))]
    for x in (-w / 4, w / 4):
        for z in (-d / 4, d / 4):
            parts.append(Part(torus(0.07, 0.008), ring, (x, 0.014, z), weight=2))
    return parts


def hood(w: float = 0.8, chimney: float = 0.42) -> list[Part]:
    """A steel extractor hood (origin at its lower edge) with a ``chimney`` metres tall."""
    body = steel((0.72, 0.73, 0.75))
    return [
        Part(Box((w, 0.12, 0.5)), body, (0, 0.06, 0)),
        Part(Box((w * 0.8, 0.2, 0.4), skip=("-y",)), body, (0, 0.22, -0.03)),
        Part(Box((0.3, chimney, 0.25), skip=("-y", "+y")), body, (0, 0.32 + chimney / 2, -0.08)),
    ]


def shelf_unit(
    w: float,
    h: float,
    d: float,
    rng: np.random.Generator,
    *,
    books: int = 56,
    material: Material = WOOD,
) -> list[Part]:
    """An open shelf unit with rows of books of random colours and sizes."""
    parts = [Part(Box((0.03, h, d)), material, (x, h / 2, 0)) for x in (-w / 2, w / 2)]
    parts.append(Part(Rect(w, h), material, (0, h / 2, -d / 2), weight=0.5))
    levels = np.linspace(0.02, h - 0.02, 5)
    for y in levels:
        parts.append(Part(Box((w, 0.025, d)), material, (0, y, 0)))
    per = books // 4
    for row in range(4):
        x = -w / 2 + 0.04
        for _ in range(per):
            bw = rng.uniform(0.03, 0.06)
            bh = rng.uniform(0.17, min(0.27, levels[1] - levels[0] - 0.03))
            if x + bw > w / 2 - 0.03:
                break
            col = tuple(rng.uniform(0.15, 0.85, 3) * np.array([1.0, 0.8, 0.7]))
            # Only a book's spine and top show (its neighbours hide the sides), sampled
            # denser than the boards: a spine is only a few centimetres wide.
            parts.append(
                Part(
                    Box((bw, bh, d * 0.8), skip=("-y", "-z", "+x", "-x")),
                    matte(col, 0.05),
                    (x + bw / 2, levels[row] + 0.0125 + bh / 2, 0.0),
                    weight=2.5,
                )
            )
            x += bw + rng.uniform(0.0, 0.008)
    return parts


def rug(w: float, d: float, rgb, stripe) -> list[Part]:
    # As thick as a decal's gap, so the floor's Gaussians stay under it.
    return [
        Part(
            Box((w, DECAL_GAP, d), skip=("-y",)),
            Material(fabric(rgb, stripe, 0.12, 0.02), gloss=0.0),
            (0, DECAL_GAP / 2, 0),
        )
    ]


def dog_bed(r: float = 0.4, rgb=(0.55, 0.25, 0.25)) -> list[Part]:
    cloth = Material(fabric(rgb, (0.45, 0.18, 0.18), 0.05), gloss=0.01)
    cush = Material(fabric((0.85, 0.80, 0.70), None), gloss=0.01)
    return [
        Part(torus(r - 0.09, 0.09), cloth, (0, 0.09, 0), scale=(1.0, 0.9, 1.0)),
        Part(disk(r - 0.08), cush, (0, 0.06, 0)),
        Part(disk(r), cloth, (0, 0.005, 0), rot=rot_x(math.pi), weight=0.3),
    ]


# -- the court ----------------------------------------------------------------------------
def planks(light=(0.80, 0.58, 0.35), width_m: float = 0.08):
    """Sports-hall parquet: long planks along x, each with its own tint, fine grain streaks
    and dark seams."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        row = np.floor(uv[:, 1] / width_m)
        zero = np.zeros_like(row)
        off = value_noise(np.stack([row + 0.5, zero, zero], 1), 1.0, seed) * 3.0
        col = np.floor(uv[:, 0] / 1.2 + off)
        tint = value_noise(np.stack([row + 0.5, col + 0.5, zero], 1), 1.0, seed + 1) - 0.5
        streak = (
            value_noise(np.stack([uv[:, 0] * 3.0, uv[:, 1] * 90.0, zero], 1), 1.0, seed + 2) - 0.5
        )
        seam = np.minimum((uv[:, 1] / width_m) % 1.0, 1 - (uv[:, 1] / width_m) % 1.0)
        shade = (1 + 0.16 * tint + 0.07 * streak) * (0.8 + 0.2 * np.clip(seam / 0.08, 0, 1))
        return np.asarray(light, np.float64)[None] * shade[:, None]

    return f


def court_floor(w: float, d: float) -> list[Part]:
    """A basketball half court (``w`` × ``d``; uv origin at a corner) with painted lines."""
    cx, cz = w / 2, d / 2
    segs = [
        (0.3, 0.3, w - 0.3, 0.3),
        (0.3, d - 0.3, w - 0.3, d - 0.3),
        (0.3, 0.3, 0.3, d - 0.3),
        (w - 0.3, 0.3, w - 0.3, d - 0.3),
        (cx, 0.3, cx, d - 0.3),
        (0.3, cz - 1.0, 2.6, cz - 1.0),
        (0.3, cz + 1.0, 2.6, cz + 1.0),
        (2.6, cz - 1.0, 2.6, cz + 1.0),
    ]
    circles = [(cx, cz, 1.2), (2.6, cz, 0.9)]
    tex = lines(planks(), (0.95, 0.95, 0.92), segs, circles, width_m=0.06)
    paint = Material(tex, gloss=0.14, shininess=8)
    return [Part(Rect(w, d), paint, rot=FACING_UP)]


def dome(radius: float) -> list[Part]:
    """The capture dome seen from inside: panelled white walls, darker towards the floor."""
    pan = panels((0.78, 0.78, 0.80), (0.35, 0.35, 0.38), 1.1, 0.05)

    def shade(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        k = 0.7 + 0.3 * np.clip(p[:, 1] / radius, 0, 1)
        return pan(p, uv, seed) * k[:, None]

    return [
        Part(sphere(radius, flip=True, y0=-0.05), Material(shade, gloss=0.02)),
        Part(disk(radius), matte((0.25, 0.25, 0.27), 0.1), (0, -0.2, 0), weight=0.4),
    ]


def hoop() -> list[Part]:
    """A basketball hoop standing at the origin, the ring towards +z."""
    pole = Material(solid((0.15, 0.2, 0.35), 0.03), gloss=0.2)
    board = Material(
        lines(
            solid((0.95, 0.95, 0.95), 0.01),
            (0.8, 0.15, 0.1),
            [
                (0.6, 0.35, 0.6, 0.8),
                (1.2, 0.35, 1.2, 0.8),
                (0.6, 0.35, 1.2, 0.35),
                (0.6, 0.8, 1.2, 0.8),
            ],
            width_m=0.05,
        ),
        gloss=0.25,
    )
    rim = Material(solid((0.9, 0.35, 0.05), 0.03), gloss=0.3)
    net = Material(solid((0.95, 0.95, 0.95), 0.05), gloss=0.0, opacity=0.45)
    return [
        Part(cylinder(0.07, 3.2, bottom=False), pole),
        Part(Box((0.12, 0.12, 1.0)), pole, (0, 3.0, 0.5)),
        Part(Box((1.8, 1.05, 0.04)), board, (0, 3.3, 1.0), weight=1.3),
        Part(torus(0.23, 0.012), rim, (0, 3.05, 1.28), weight=3),
        Part(cone(0.15, 0.23, 0.4, bottom=False), net, (0, 2.65, 1.28), weight=0.7),
    ]
