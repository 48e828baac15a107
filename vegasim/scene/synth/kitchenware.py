"""Small static props, as lists of parts in each prop's own frame: tableware and kitchenware
(plates, pots, a kettle, a toaster), and the things a kitchen hangs on its walls or keeps
about (plants, pictures, a clock, a lamp, a stool, a sink, a towel).

The conventions are those of :mod:`.props` (standing on y = 0 at the origin, front facing +z,
sizes in metres); :mod:`.props` holds the room shells and the furniture these stand on.
"""

from __future__ import annotations

import math

import numpy as np

from .objects import Part
from .props import WOOD
from .surfaces import Box, Lathe, Rect, cone, cylinder, disk, sphere, torus
from .textures import (
    Material,
    ceramic,
    fabric,
    fbm,
    foliage,
    lines,
    matte,
    metal,
    solid,
    steel,
    wood,
)
from .xform import rot_x, rot_y, rot_z

# -- tableware and kitchenware ------------------------------------------------------------
# Height of a flat-bottomed item's inside above the surface it stands on: clear of that
# surface's Gaussians (3 σ of their thickness), so the table never shows through a plate.
FOOT = 0.008


def plate(r: float = 0.12, rgb=(0.93, 0.93, 0.90)) -> list[Part]:
    prof = np.array([[0.0, FOOT], [r * 0.7, FOOT], [r * 0.95, FOOT + 0.014], [r, FOOT + 0.019]])
    return [Part(Lathe(prof), ceramic(rgb))]


def bowl(r: float = 0.08, rgb=(0.85, 0.55, 0.35)) -> list[Part]:
    prof = np.array([[0.0, FOOT], [r * 0.5, FOOT], [r * 0.85, r * 0.35], [r, r * 0.75]])
    return [Part(Lathe(prof), ceramic(rgb))]


def cup(r: float = 0.04, h: float = 0.09, rgb=(0.9, 0.9, 0.88)) -> list[Part]:
    m = ceramic(rgb)
    return [
        Part(cylinder(r, h, top=False), m),
        Part(torus(0.025, 0.007), m, (r + 0.01, h / 2, 0), rot=rot_x(math.pi / 2)),
    ]


def pot(r: float = 0.12, h: float = 0.14, rgb=(0.72, 0.72, 0.74), lid: bool = True) -> list[Part]:
    """A steel pot with two handles; ``lid=False`` leaves the lid to a separate object."""
    m = steel(rgb)
    parts = [
        Part(cylinder(r, h, top=False), m),
        Part(Box((0.05, 0.02, 0.03)), matte((0.1, 0.1, 0.1)), (r + 0.02, h * 0.8, 0), weight=2),
        Part(Box((0.05, 0.02, 0.03)), matte((0.1, 0.1, 0.1)), (-r - 0.02, h * 0.8, 0), weight=2),
    ]
    if lid:
        parts += [
            Part(disk(r * 1.02), m, (0, h + 0.005, 0)),
            Part(sphere(0.018), matte((0.1, 0.1, 0.1)), (0, h + 0.02, 0), weight=2),
        ]
    return parts


def pan(r: float = 0.14) -> list[Part]:
    """A frying pan with its handle along +x (origin at the pan's centre, on the hob)."""
    m = Material(metal((0.18, 0.18, 0.19)), gloss=0.25, spec_tint=0.5)
    prof = np.array([[0.0, 0.0], [r * 0.85, 0.0], [r, 0.045]])
    return [
        Part(Lathe(prof), m),
        Part(
            cylinder(0.013, 0.24, bottom=True),
            Material(solid((0.08, 0.07, 0.06), 0.05), gloss=0.1),
            (r, 0.035, 0),
            rot=rot_z(-math.pi / 2 + 0.15),
        ),
    ]


def steak() -> list[Part]:
    meat = Material(solid((0.75, 0.30, 0.28), 0.25, 60.0), gloss=0.15)
    return [Part(sphere(1.0, y0=-0.2), meat, (0, 0.005, 0), scale=(0.09, 0.025, 0.065))]


def bottle(r: float, h: float, rgb) -> list[Part]:
    prof = np.array(
        [[0.0, 0.0], [r, 0.0], [r, h * 0.62], [r * 0.35, h * 0.82], [r * 0.3, h], [0.0, h]]
    )
    return [Part(Lathe(prof), Material(solid(rgb, 0.03), gloss=0.35, opacity=0.9, shininess=12))]


def kettle(rgb=(0.75, 0.15, 0.12)) -> list[Part]:
    m = Material(solid(rgb, 0.03), gloss=0.3, shininess=10)
    prof = np.array([[0.0, 0.0], [0.09, 0.0], [0.1, 0.08], [0.07, 0.18], [0.03, 0.2], [0.0, 0.2]])
    return [
        Part(Lathe(prof), m),
        Part(
            torus(0.06, 0.012),
            matte((0.1, 0.1, 0.1)),
            (0, 0.22, 0),
            rot=rot_x(math.pi / 2),
            scale=(1.0, 0.8, 1.0),
        ),
        Part(cone(0.02, 0.01, 0.1, bottom=False), m, (0.08, 0.06, 0), rot=rot_z(-0.8)),
    ]


def toaster() -> list[Part]:
    m = steel((0.80, 0.80, 0.82))
    return [
        Part(Box((0.28, 0.19, 0.16), skip=("-y",)), m, (0, 0.095, 0)),
        Part(Box((0.2, 0.005, 0.03)), matte((0.05, 0.05, 0.05)), (0, 0.193, 0.035)),
        Part(Box((0.2, 0.005, 0.03)), matte((0.05, 0.05, 0.05)), (0, 0.193, -0.035)),
    ]


def microwave() -> list[Part]:
    body = matte((0.9, 0.9, 0.9), 0.02)
    door = Material(solid((0.08, 0.08, 0.09), 0.02), gloss=0.4)
    return [
        Part(Box((0.5, 0.3, 0.38), skip=("-y",)), body, (0, 0.15, 0)),
        Part(Rect(0.33, 0.22), door, (-0.05, 0.15, 0.192), weight=1.5),
        Part(Rect(0.09, 0.24), matte((0.2, 0.2, 0.22)), (0.19, 0.15, 0.192), weight=1.5),
    ]


def cutting_board() -> list[Part]:
    return [
        Part(
            Box((0.4, 0.025, 0.28), skip=("-y",)),
            Material(wood((0.78, 0.6, 0.4), (0.6, 0.42, 0.26), 0.006), gloss=0.05),
            (0, 0.0125, 0),
        )
    ]


def fruit_bowl(rng: np.random.Generator) -> list[Part]:
    parts = bowl(0.13, (0.35, 0.45, 0.55))
    for k in range(5):
        a = 2 * math.pi * k / 5 + rng.uniform(-0.2, 0.2)
        col = [(0.75, 0.1, 0.08), (0.55, 0.75, 0.2), (0.95, 0.55, 0.1)][k % 3]
        parts.append(
            Part(
                sphere(0.038),
                Material(solid(col, 0.1, 30), gloss=0.2),
                (0.055 * math.cos(a), 0.07, 0.055 * math.sin(a)),
            )
        )
    return parts


def plant(
    rng: np.random.Generator, *, height: float = 0.6, pot_r: float = 0.13, leaves: int = 14
) -> list[Part]:
    """A potted plant: terracotta pot, soil, a stem and flattened leaves fanning out."""
    terra = Material(solid((0.66, 0.33, 0.2), 0.08, 20), gloss=0.04)
    leaf = Material(foliage(), gloss=0.12)
    stem = Material(solid((0.25, 0.35, 0.12), 0.1), gloss=0.02)
    ph = pot_r * 1.6
    parts = [
        Part(cone(pot_r * 0.75, pot_r, ph, bottom=False), terra),
        Part(disk(pot_r * 0.95), matte((0.22, 0.15, 0.1), 0.2), (0, ph * 0.9, 0)),
        Part(cylinder(0.012, height * 0.7, bottom=False, top=False), stem, (0, ph * 0.9, 0)),
    ]
    for k in range(leaves):
        yaw = 2 * math.pi * k / leaves * 2.6 + rng.uniform(-0.3, 0.3)
        y = ph + (0.15 + 0.8 * k / leaves) * height * 0.75
        tilt = rng.uniform(0.5, 1.1)
        length = rng.uniform(0.10, 0.16) * height / 0.6
        rot = rot_y(yaw) @ rot_x(-tilt)
        centre = np.array([0.0, y, 0.0]) + rot @ np.array([0.0, 0.0, length * 0.8])
        parts.append(
            Part(sphere(1.0), leaf, tuple(centre), rot=rot, scale=(length * 0.45, 0.008, length))
        )
    return parts


def picture(w: float, h: float, rng: np.random.Generator) -> list[Part]:
    """A framed painting facing +z (an abstract landscape of coloured noise)."""
    pal = rng.uniform(0.2, 0.9, (3, 3))

    def paint(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        t = fbm(p, 6.0, seed, 4)
        sky = (p[:, 1] > (0.05 * np.sin(p[:, 0] * 9))).astype(float)
        base = pal[0] * (1 - t[:, None]) + pal[1] * t[:, None]
        return base * (1 - sky[:, None]) + (pal[2] * 0.5 + 0.45) * sky[:, None]

    fr = Material(wood((0.3, 0.2, 0.1), (0.2, 0.12, 0.06)), gloss=0.1)
    return (
        [Part(Rect(w, h), Material(paint, gloss=0.05), (0, 0, 0.01), weight=1.5)]
        + [
            Part(Box((w + 0.08, 0.04, 0.03)), fr, (0, y, 0.01))
            for y in (-h / 2 - 0.02, h / 2 + 0.02)
        ]
        + [Part(Box((0.04, h, 0.03)), fr, (x, 0, 0.01)) for x in (-w / 2 - 0.02, w / 2 + 0.02)]
    )


def clock_face(r: float = 0.16) -> list[Part]:
    """A wall clock facing +z (hands are a separate, moving object)."""
    face = Material(
        lines(
            solid((0.95, 0.95, 0.92), 0.01),
            (0.1, 0.1, 0.1),
            segments=[
                (
                    r * math.cos(a) * 0.8 + r,
                    r * math.sin(a) * 0.8 + r,
                    r * math.cos(a) * 0.92 + r,
                    r * math.sin(a) * 0.92 + r,
                )
                for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)
            ],
            width_m=0.012,
        ),
        gloss=0.2,
    )
    rim = Material(solid((0.15, 0.15, 0.15), 0.02), gloss=0.3)
    return [
        Part(Rect(2 * r, 2 * r), face, (0, 0, 0.01), weight=1.5),
        Part(torus(r, 0.015), rim, (0, 0, 0.015), rot=rot_x(math.pi / 2)),
    ]


def clock_hands(r: float = 0.16) -> list[Part]:
    """Two hands in the local x-y plane, pointing up (+y), pivoting at the origin."""
    m = matte((0.08, 0.08, 0.08), 0.0)
    return [
        Part(Box((0.012, r * 0.85, 0.004)), m, (0, r * 0.38, 0)),
        Part(Box((0.018, r * 0.55, 0.004)), m, (0, r * 0.25, 0.005), rot=rot_z(2.0)),
        Part(disk(0.015), m, (0, 0, 0.008), rot=rot_x(math.pi / 2)),
    ]


def pendant_lamp(drop: float = 0.7, rgb=(0.15, 0.35, 0.3)) -> list[Part]:
    """A lamp hanging ``drop`` metres below its pivot (the origin): cord, shade, bulb."""
    shade = Material(solid(rgb, 0.03), gloss=0.25)
    bulb = Material(solid((1.0, 0.95, 0.8), 0.0), gloss=0.0, emissive=True)
    return [
        Part(cylinder(0.006, drop, bottom=False, top=False), matte((0.1, 0.1, 0.1)), (0, -drop, 0)),
        Part(cone(0.18, 0.04, 0.2, bottom=False, top=True), shade, (0, -drop - 0.2, 0)),
        Part(sphere(0.045), bulb, (0, -drop - 0.17, 0), weight=2),
    ]


def stool(rgb=(0.2, 0.2, 0.22)) -> list[Part]:
    m = Material(solid(rgb, 0.04), gloss=0.2)
    parts = [Part(cylinder(0.17, 0.04), WOOD, (0, 0.64, 0))]
    for k in range(3):
        a = 2 * math.pi * k / 3
        parts.append(
            Part(
                cylinder(0.015, 0.66, bottom=False, top=False),
                m,
                (0.12 * math.cos(a), 0.0, 0.12 * math.sin(a)),
            )
        )
    return parts


def sink() -> list[Part]:
    """A steel sink basin inset in a worktop (origin at the worktop surface) and a tap."""
    m = steel((0.75, 0.76, 0.78))
    return [
        Part(Box((0.5, 0.2, 0.4), skip=("+y",), inward=True), m, (0, -0.1, 0)),
        Part(cylinder(0.015, 0.3, bottom=False), m, (0, 0, -0.25)),
        Part(Box((0.03, 0.03, 0.18)), m, (0, 0.3, -0.17)),
    ]


def towel(rgb=(0.85, 0.3, 0.25)) -> list[Part]:
    return [
        Part(
            Box((0.3, 0.45, 0.012)),
            Material(fabric(rgb, (0.95, 0.95, 0.95), 0.05), gloss=0.0),
            (0, -0.225, 0),
        )
    ]
