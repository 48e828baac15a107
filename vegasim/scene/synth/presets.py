"""The preset scenes and their registry.

- ``quickstart``: a small room with a table, a walking person, a ball bouncing on the table,
  a candle flame and a plant; ~50K Gaussians, 90 frames: the demo and CI scene.
- ``kitchen``: the Neu3D ``flame_steak`` analogue: 49 objects, ~10K Gaussians each on
  average, 10 of them moving (a cook, a seated diner, a dog, a flambé flame, a shaken pan and
  its steak, a rolling ball, clock hands, a swinging lamp, a rattling lid); 300 frames, a
  front-arc rig.
- ``court``: the Panoptic ``basketball`` analogue: 10 objects, ~25K each, six players and
  the ball moving inside a capture dome; 150 frames, a dome rig.

``PRESETS`` is a plain dict (name -> builder): a new preset is one function and one entry.
Counts per object are heavy-tailed like the paper's Fig. 13 (a few big background objects,
many small props).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...errors import UserError
from ..base import Role
from ..rigs import dome as dome_rig
from ..rigs import front_arc
from . import actors as A
from . import kitchenware as K
from . import props as P
from .objects import ObjectSpec, Part
from .scene import SynthScene
from .shading import Lighting
from .surfaces import Rect, cylinder, disk, sphere
from .textures import Material, checker, matte, solid, steel, tiles, wood
from .xform import rot_x, rot_y

FPS = 30.0


def _normalise(specs: list[ObjectSpec], total: int) -> list[ObjectSpec]:
    """Rescale the specs' counts so they sum to ``total`` (the counts written in a preset
    are the relative sizes of its objects; the total is the paper's figure)."""
    k = total / sum(s.n for s in specs)
    return [
        ObjectSpec(s.name, s.role, s.parts, int(round(s.n * k)), s.motion, s.pos, s.rot)
        for s in specs
    ]


def _s(
    name: str,
    role: Role,
    parts: list[Part],
    n: int,
    pos=(0.0, 0.0, 0.0),
    yaw_deg: float = 0.0,
    motion=None,
) -> ObjectSpec:
    return ObjectSpec(
        name,
        role,
        tuple(parts),
        int(n),
        motion,
        (float(pos[0]), float(pos[1]), float(pos[2])),
        rot_y(math.radians(yaw_deg)),
    )


# -- quickstart -------------------------------------------------------------------------------
def quickstart(seed: int, scale: float, frames: int) -> SynthScene:
    """A few objects, ~50K Gaussians, 3 s (see the module docstring)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 10_001]))
    w, d, h = 6.0, 5.0, 2.6
    wall = Material(solid((0.86, 0.82, 0.74), 0.05, 3.0), gloss=0.01)
    floor = Material(
        tiles((0.55, 0.38, 0.24), (0.48, 0.32, 0.2), (0.3, 0.22, 0.15), 0.5, 0.01), gloss=0.08
    )
    room = (
        P.floor(w, d, floor)
        + P.walls(w, d, h, wall)
        + P.ceiling(w, d, h, matte((0.93, 0.93, 0.9), 0.02))
    )
    win = [
        Part(
            p.shape,
            p.material,
            tuple(np.array([-w / 2 + P.DECAL_GAP, 1.45, -0.6]) + P.FACING_X @ np.asarray(p.pos)),
            P.FACING_X @ p.rot,
            p.scale,
            weight=p.weight,
        )
        for p in P.window(1.3, 1.0)
    ]
    art = [
        Part(
            p.shape,
            p.material,
            tuple(np.array([0.9, 1.5, -d / 2 + P.DECAL_GAP]) + np.asarray(p.pos)),
            p.rot,
            p.scale,
            weight=p.weight,
        )
        for p in K.picture(0.8, 0.55, rng)
    ]
    candle = [
        Part(
            cylinder(0.03, 0.14),
            Material(solid((0.95, 0.93, 0.85), 0.03), gloss=0.1),
            (0.35, 0.75, -0.15),
        )
    ]
    walker = A.humanoid("walk", A.ellipse_path((0.0, -1.65), 1.5, 0.3, 8.0, phase=1.2), freq_hz=0.9)
    ball = A.bouncing((-0.35, -0.68), (0.25, -0.75), 0.07, 0.35, 0.75, 3.0, base_y=0.75)
    specs = [
        _s("room", "background", room + win + art, 24_000),
        _s("table", "static", P.table(1.2, 0.7) + candle, 7_000, (0, 0, -0.8)),
        _s(
            "plant",
            "static",
            K.plant(rng, height=0.9, pot_r=0.16, leaves=16),
            5_000,
            (-2.3, 0, -1.8),
        ),
        _s(
            "person",
            "dynamic",
            A.humanoid_parts(A.Outfit(shirt=(0.75, 0.25, 0.2), trousers=(0.2, 0.25, 0.4))),
            12_000,
            motion=walker,
        ),
        _s(
            "ball",
            "dynamic",
            A.ball_parts(0.07, (0.2, 0.45, 0.85), (0.95, 0.95, 0.9)),
            2_500,
            motion=ball,
        ),
        _s(
            "flame",
            "dynamic",
            A.flame_parts(0.09, 0.022),
            1_500,
            motion=A.Flame((0.35, 0.89, -0.95), 0.09, seed),
        ),
    ]

    def rig(width: int, height: int):
        return front_arc(
            (0.0, 1.0, -0.8), 2.4, n=12, width=width, height=height, arc_deg=110, height_offset=0.3
        )

    n = frames or 90
    return SynthScene(
        "quickstart",
        _normalise(specs, 50_000),
        seed=seed,
        scale=scale,
        fps=FPS,
        n_frames=n,
        rig=rig,
    )


# -- kitchen ------------------------------------------------------------------------------------
def kitchen(seed: int, scale: float, frames: int) -> SynthScene:
    """The flame_steak analogue (see the module docstring)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 10_002]))
    w, d, h = 6.4, 5.6, 2.7
    cz = 0.2  # the room spans z in [-2.6, 3.0]
    floor_m = Material(checker((0.82, 0.80, 0.74), (0.36, 0.35, 0.34), 0.4), gloss=0.12)
    wall_m = Material(solid((0.90, 0.86, 0.78), 0.04, 2.5), gloss=0.01)
    splash = Material(tiles((0.55, 0.70, 0.72), None, (0.9, 0.9, 0.88), 0.15, 0.008), gloss=0.2)
    door = Material(wood((0.5, 0.33, 0.2), (0.38, 0.24, 0.13)), gloss=0.06)
    walls = P.walls(w, d, h, wall_m, backsplash=splash, splash_y=(0.92, 1.5))
    walls.append(Part(Rect(0.9, 2.05), door, (1.6, 1.025, d / 2 - P.DECAL_GAP), rot=P.FACING_NEG_Z))
    cab = Material(solid((0.32, 0.42, 0.36), 0.03), gloss=0.1)  # sage green units
    white = Material(solid((0.93, 0.92, 0.88), 0.02), gloss=0.1)
    top = P.granite()

    def on_wall_x(parts: list[Part], x: float, y: float, z: float, facing: np.ndarray):
        return [
            Part(
                p.shape,
                p.material,
                tuple(np.array([x, y, z]) + facing @ np.asarray(p.pos)),
                facing @ p.rot,
                p.scale,
                weight=p.weight,
            )
            for p in parts
        ]

    pan_pos = (0.5, 0.935, -0.85)
    lid_pos = (0.75, 0.92 + 0.14 + 0.004, -2.3)
    lamp_pivot = (-2.3, h, -0.6)
    clock_pos = (1.25, 1.95, -d / 2 + cz + P.DECAL_GAP)
    chairs = [
        ((-2.3, -1.25), 0.0),
        ((-2.3, 0.05), 180.0),
        ((-3.05, -0.6), 90.0),
        ((-1.55, -0.6), 270.0),
    ]
    specs = [
        # background: the room shell
        _s("floor", "background", P.floor(w, d, floor_m), 40_000, (0, 0, cz)),
        _s("walls", "background", walls, 56_000, (0, 0, cz)),
        _s(
            "ceiling",
            "background",
            P.ceiling(w, d, h, matte((0.95, 0.95, 0.93), 0.02)),
            11_000,
            (0, 0, cz),
        ),
        _s(
            "window",
            "background",
            on_wall_x(P.window(1.5, 1.1), -w / 2 + P.DECAL_GAP, 1.55, -0.6, P.FACING_X),
            6_000,
        ),
        # big furniture
        _s(
            "back_counter",
            "static",
            P.cabinet(4.2, 0.88, 0.6, cab, top=top),
            42_000,
            (-0.55, 0, -2.3),
        ),
        _s("upper_cabinets", "static", P.cabinet(3.0, 0.7, 0.35, cab), 15_000, (-1.1, 1.55, -2.42)),
        _s(
            "island",
            "static",
            P.cabinet(2.0, 0.88, 0.8, white, top=top, doors=0.5),
            36_000,
            (0, 0, -0.95),
        ),
        _s("fridge", "static", P.fridge(), 18_000, (2.3, 0, -2.2)),
        _s("hob", "static", P.hob(), 5_000, (0.35, 0.92, -0.95)),
        _s("hood", "static", P.hood(), 8_000, (0.35, 1.95, -0.95)),
        _s("sink", "static", K.sink(), 4_000, (-1.3, 0.92, -2.3)),
        _s("dining_table", "static", P.table(1.4, 0.8), 14_000, (-2.3, 0, -0.6)),
        *[
            _s(f"chair_{k}", "static", P.chair(), 5_000, (x, 0, z), yaw)
            for k, ((x, z), yaw) in enumerate(chairs)
        ],
        _s("shelves", "static", P.shelf_unit(1.2, 1.8, 0.35, rng), 20_000, (3.0, 0, 1.0), 270),
        _s(
            "rug",
            "static",
            P.rug(2.2, 1.0, (0.55, 0.2, 0.18), (0.8, 0.65, 0.3)),
            7_000,
            (0.6, 0, 0.3),
        ),
        _s("dog_bed", "static", P.dog_bed(), 6_000, (2.45, 0, -0.5)),
        _s(
            "plant_big",
            "static",
            K.plant(rng, height=1.1, pot_r=0.2, leaves=20),
            7_000,
            (-2.8, 0, -2.1),
        ),
        _s(
            "plant_small",
            "static",
            K.plant(rng, height=0.35, pot_r=0.08, leaves=10),
            4_000,
            (-0.75, 0.92, -0.75),
        ),
        _s(
            "picture",
            "static",
            on_wall_x(K.picture(0.9, 0.6, rng), w / 2 - P.DECAL_GAP, 1.6, -1.0, P.FACING_NEG_X),
            4_000,
        ),
        _s("clock", "static", K.clock_face(), 2_000, clock_pos),
        _s("pot", "static", K.pot(lid=False), 4_000, (0.75, 0.92, -2.3)),
        _s("kettle", "static", K.kettle(), 3_000, (0.1, 0.92, -2.35)),
        _s("toaster", "static", K.toaster(), 3_000, (-0.45, 0.92, -2.4)),
        _s("microwave", "static", K.microwave(), 5_000, (1.35, 0.92, -2.35)),
        _s("cutting_board", "static", K.cutting_board(), 2_500, (-0.4, 0.92, -0.85)),
        _s("fruit_bowl", "static", K.fruit_bowl(rng), 3_000, (-2.3, 0.75, -0.6)),
        *[
            _s(f"plate_{k}", "static", K.plate(), 1_500, (x, 0.75, z))
            for k, (x, z) in enumerate([(-2.3, -0.9), (-2.3, -0.3), (-2.75, -0.6)])
        ],
        *[
            _s(f"cup_{k}", "static", K.cup(), 1_000, (x, 0.75, z))
            for k, (x, z) in enumerate([(-2.0, -0.85), (-2.6, -0.3)])
        ],
        *[
            _s(f"bottle_{k}", "static", K.bottle(0.035, 0.28, c), 1_000, (x, 0.92, -2.45))
            for k, (x, c) in enumerate(
                [(-2.0, (0.15, 0.4, 0.2)), (-1.9, (0.5, 0.15, 0.1)), (-1.8, (0.8, 0.7, 0.4))]
            )
        ],
        _s("stool", "static", K.stool(), 3_000, (-1.35, 0, -0.55)),
        _s("towel", "static", K.towel(), 1_500, (-0.3, 0.85, -1.99)),
        # moving
        _s(
            "cook",
            "dynamic",
            A.humanoid_parts(
                A.Outfit(
                    shirt=(0.9, 0.9, 0.92),
                    trousers=(0.15, 0.15, 0.18),
                    apron=(0.2, 0.25, 0.45),
                    skin=(0.72, 0.52, 0.4),
                )
            ),
            30_000,
            motion=A.humanoid("cook", A.standing((0.15, 0, -1.7), 0, 8), freq_hz=0.5),
        ),
        _s(
            "diner",
            "dynamic",
            A.humanoid_parts(
                A.Outfit(
                    shirt=(0.7, 0.45, 0.2),
                    stripe=(0.55, 0.3, 0.12),
                    trousers=(0.25, 0.3, 0.45),
                    skin=(0.88, 0.70, 0.58),
                    hair=(0.55, 0.35, 0.15),
                )
            ),
            24_000,
            motion=A.humanoid("seated_wave", A.standing((-2.3, 0, 0.12), 180, 5), seat_height=0.47),
        ),
        _s(
            "dog",
            "dynamic",
            A.dog_parts(),
            12_000,
            motion=A.dog("walk", A.ellipse_path((1.3, 0.05), 1.0, 0.42, 8.0), freq_hz=1.7),
        ),
        _s(
            "flame",
            "dynamic",
            A.flame_parts(0.26, 0.065),
            5_000,
            motion=A.Flame((pan_pos[0], pan_pos[1] + 0.04, pan_pos[2]), 0.26, seed),
        ),
        _s("pan", "dynamic", K.pan(), 4_000, motion=A.shaking(pan_pos)),
        _s(
            "steak",
            "dynamic",
            K.steak(),
            2_000,
            motion=A.shaking(pan_pos, offset=(0.0, 0.008, 0.0), colour=A.browning(0.12)),
        ),
        _s(
            "ball",
            "dynamic",
            A.ball_parts(0.06, (0.9, 0.85, 0.1), (0.2, 0.5, 0.9), 0.05),
            2_000,
            motion=A.bouncing((-0.95, 0.1), (-0.15, 0.35), 0.06, 0.45, 0.8, 5.0),
        ),
        _s(
            "clock_hands",
            "dynamic",
            K.clock_hands(),
            600,
            motion=A.spinning((clock_pos[0], clock_pos[1], clock_pos[2] + 0.02), np.eye(3), 12.0),
        ),
        _s(
            "pendant_lamp",
            "dynamic",
            K.pendant_lamp(),
            3_000,
            motion=A.swinging(lamp_pivot, 6.0, 2.4),
        ),
        _s(
            "pot_lid",
            "dynamic",
            [
                Part(disk(0.122), steel((0.72, 0.72, 0.74))),
                Part(sphere(0.018), matte((0.1, 0.1, 0.1)), (0, 0.015, 0), weight=2),
            ],
            1_000,
            motion=A.Rigid(_rattle(lid_pos)),
        ),
    ]

    def rig(width: int, height: int):
        return front_arc(
            (0.1, 1.0, -1.0), 3.0, n=20, width=width, height=height, arc_deg=80, height_offset=0.2
        )

    n = frames or 300
    return SynthScene(
        "kitchen",
        _normalise(specs, 49 * 10_130),
        seed=seed,
        scale=scale,
        fps=FPS,
        n_frames=n,
        rig=rig,
    )


def _rattle(pos) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    """A lid rattling on a boiling pot: small hops and tilts."""
    p = np.asarray(pos, float)

    def fn(t: float) -> tuple[np.ndarray, np.ndarray]:
        hop = 0.006 * max(0.0, math.sin(2 * math.pi * 5.0 * t)) ** 2
        tilt = math.radians(3.0) * math.sin(2 * math.pi * 2.3 * t)
        return rot_x(tilt), p + np.array([0.0, hop, 0.0])

    return fn


# -- court --------------------------------------------------------------------------------------
def court(seed: int, scale: float, frames: int) -> SynthScene:
    """The basketball analogue (see the module docstring)."""
    teams = [((0.85, 0.85, 0.9), (0.1, 0.12, 0.3)), ((0.8, 0.15, 0.12), (0.15, 0.15, 0.15))]
    skins = [
        (0.85, 0.65, 0.52),
        (0.55, 0.38, 0.27),
        (0.75, 0.55, 0.42),
        (0.42, 0.28, 0.2),
        (0.9, 0.72, 0.6),
        (0.65, 0.45, 0.33),
    ]
    paths = [
        A.ellipse_path((0.3, 0.2), 1.6, 1.0, 7.0, phase=0.0),
        A.ellipse_path((-0.6, -0.4), 1.2, 1.4, 8.0, phase=2.0, clockwise=True),
        A.ellipse_path((0.8, -0.6), 1.0, 0.8, 5.5, phase=4.0),
        A.ellipse_path((-0.8, 0.7), 1.3, 0.7, 6.5, phase=1.0, clockwise=True),
        A.ellipse_path((0.0, 0.0), 2.2, 1.6, 10.0, phase=3.0),
        A.standing((-2.2, 0, 0.2), 90, 25, 4.0),
    ]
    styles = ["dribble", "run", "run", "walk", "run", "wave"]
    specs = [
        _s("court_floor", "background", P.court_floor(8.0, 6.0), 46_000),
        _s("dome", "background", P.dome(7.0), 50_000),
        _s("hoop", "static", P.hoop(), 14_000, (-6.3, 0, 0), 90),
    ]
    for k in range(6):
        shirt, pants = teams[k % 2]
        outfit = A.Outfit(
            shirt=shirt,
            trousers=pants,
            skin=skins[k],
            short_sleeves=True,
            hair=(0.08, 0.06, 0.05) if k % 3 else (0.35, 0.22, 0.1),
        )
        freq = 1.25 if styles[k] != "walk" else 0.9
        specs.append(
            _s(
                f"player_{k}",
                "dynamic",
                A.humanoid_parts(outfit),
                22_000,
                motion=A.humanoid(styles[k], paths[k], freq_hz=freq, phase=k),
            )
        )
    specs.append(
        _s(
            "ball",
            "dynamic",
            A.ball_parts(0.12),
            8_000,
            motion=A.Rigid(_dribbled(paths[0], 1.25, 0.12)),
        )
    )

    def rig(width: int, height: int):
        return dome_rig(
            (0.0, 1.0, 0.0), 4.2, n=31, width=width, height=height, min_elev_deg=10, max_elev_deg=55
        )

    n = frames or 150
    lighting = Lighting(
        key_dir=(0.2, 1.0, 0.3), key=0.45, fill_dir=(-0.3, 0.5, -0.6), fill=0.25, ambient=0.5
    )
    return SynthScene(
        "court",
        _normalise(specs, 10 * 25_210),
        seed=seed,
        scale=scale,
        fps=FPS,
        n_frames=n,
        rig=rig,
        lighting=lighting,
    )


def _dribbled(path: A.Path, freq_hz: float, radius: float):
    """The ball of a dribbling player: in front of the right hand, bouncing twice per stride."""

    def fn(t: float) -> tuple[np.ndarray, np.ndarray]:
        pos, yaw = path(t)
        ry = rot_y(yaw)
        side = ry @ np.array([-0.3, 0.0, 0.35])
        u = (2 * freq_hz * t) % 1.0
        y = radius + (0.85 - radius) * abs(math.cos(math.pi * u))
        return ry @ rot_x(4 * math.pi * freq_hz * t), pos + side + np.array([0.0, y, 0.0])

    return fn


# -- registry -----------------------------------------------------------------------------------
PRESETS: dict[str, Callable[[int, float, int], SynthScene]] = {
    "quickstart": quickstart,
    "kitchen": kitchen,
    "court": court,
}


def build_preset(name: str, *, seed: int = 0, scale: float = 1.0, frames: int = 0) -> SynthScene:
    """Build a preset scene. ``frames`` 0 uses the preset's length; ``scale`` multiplies
    every object's Gaussian count. Unknown names raise :class:`UserError` listing the
    valid ones."""
    if name not in PRESETS:
        raise UserError(
            f"unknown preset {name!r} (expected one of: {', '.join(sorted(PRESETS))})",
            where="scene.preset",
        )
    if frames < 0:
        raise UserError(f"frames must be >= 0 (got {frames})", where="scene.frames")
    if not scale > 0:
        raise UserError(f"scale must be > 0 (got {scale})", where="scene.scale")
    return PRESETS[name](int(seed), float(scale), int(frames))
