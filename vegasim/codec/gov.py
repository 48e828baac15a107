"""GOV planning (paper §5.4): which frames are key frames.

The cost of a frame is ``C = R + λ·D`` (Eq. 5). Units, fixed here so that λ means something:
**R in bytes** (what the frame adds to the stream) and **D the sum of squared errors over 8-bit
RGB values in [0, 255]**, summed over every pixel, channel and view of the encoder's training
rig at its training resolution (Eq. 6 summed over the rig). λ is therefore bytes per unit of
8-bit SSE.

The greedy algorithm (the paper's, with its comparison the right way round):

1. frame 0 is a key frame and frame 1 a residual frame;
2. every GOV's first residual frame is encoded and costed directly;
3. for each later frame, ``C_res`` is estimated as the mean cost of the GOV's last ``window``
   residual frames (all of them while there are fewer); when that estimate **exceeds**
   ``C_key`` (the cost of the GOV's key frame) the frame starts a new GOV, else it is encoded as
   a residual frame and its real cost joins the window.

A GOV is also closed when it reaches ``max_len`` frames, so that a chunk (and the player's
memory, which holds one GOV) stays bounded.

The planner is a pure function over a *cost oracle* that encodes a frame on request and says
what it cost, so it can be tested on a synthetic cost sequence; the encoder's oracle encodes
for real. Frames are requested strictly in order, each exactly once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class FrameCost:
    """What one encoded frame cost: R in bytes and D as the module docstring defines it."""

    rate_bytes: float
    distortion_sse: float

    def cost(self, lam: float) -> float:
        """C = R + λ·D."""
        return self.rate_bytes + lam * self.distortion_sse


class CostOracle(Protocol):
    """Encodes frames on the planner's request (in frame order) and returns their costs."""

    def key(self, frame: int) -> FrameCost:
        """Encode ``frame`` as the key frame of a new GOV."""

    def residual(self, frame: int, key_frame: int) -> FrameCost:
        """Encode ``frame`` as a residual frame of the GOV keyed at ``key_frame``."""


@dataclass(frozen=True)
class GovPlan:
    """One GOV: its key frame and residual frames (consecutive, ascending)."""

    key_frame: int
    residual_frames: tuple[int, ...]

    @property
    def frames(self) -> tuple[int, ...]:
        return (self.key_frame, *self.residual_frames)

    def __len__(self) -> int:
        return 1 + len(self.residual_frames)


@dataclass(frozen=True)
class Decision:
    """The planner's record for one frame (for reports and tests)."""

    frame: int
    kind: str
    """``key`` or ``residual``."""
    reason: str
    """``first`` (frame 0), ``after-key`` (first residual of a GOV), ``rd`` (estimate vs
    C_key), ``max-len`` (GOV full), ``fixed``."""
    estimate: float | None
    """Windowed C_res estimate compared with C_key (None where none was needed)."""
    c_key: float | None
    """C_key of the GOV the frame was compared against."""
    cost: float
    """C of the frame as encoded."""


@dataclass(frozen=True)
class Plan:
    """The GOVs and the per-frame decisions that made them."""

    govs: tuple[GovPlan, ...]
    decisions: tuple[Decision, ...]

    @property
    def key_frames(self) -> tuple[int, ...]:
        return tuple(g.key_frame for g in self.govs)

    @property
    def lengths(self) -> tuple[int, ...]:
        return tuple(len(g) for g in self.govs)


def plan_rd(
    n_frames: int,
    oracle: CostOracle,
    *,
    lam: float,
    window: int,
    max_len: int,
) -> Plan:
    """The greedy RD plan of the module docstring, encoding through ``oracle`` as it goes."""
    if n_frames < 1:
        raise ValueError("plan_rd needs at least one frame")
    if lam < 0 or window < 1 or max_len < 1:
        raise ValueError("plan_rd needs lam >= 0, window >= 1, max_len >= 1")
    govs: list[GovPlan] = []
    decisions: list[Decision] = []
    key = 0
    c_key = oracle.key(0).cost(lam)
    decisions.append(Decision(0, "key", "first", None, None, c_key))
    res: list[int] = []
    res_costs: list[float] = []
    for i in range(1, n_frames):
        length = 1 + len(res)
        if length >= max_len:
            new_key, reason, est = True, "max-len", None
        elif not res:
            new_key, reason, est = False, "after-key", None
        else:
            est = sum(res_costs[-window:]) / len(res_costs[-window:])
            new_key, reason = est > c_key, "rd"
        if new_key:
            govs.append(GovPlan(key, tuple(res)))
            prev_c_key = c_key
            key, res, res_costs = i, [], []
            c_key = oracle.key(i).cost(lam)
            decisions.append(Decision(i, "key", reason, est, prev_c_key, c_key))
        else:
            c = oracle.residual(i, key).cost(lam)
            res.append(i)
            res_costs.append(c)
            decisions.append(Decision(i, "residual", reason, est, c_key, c))
    govs.append(GovPlan(key, tuple(res)))
    return Plan(tuple(govs), tuple(decisions))


def plan_fixed(n_frames: int, oracle: CostOracle, *, length: int, lam: float = 0.0) -> Plan:
    """Fixed-length GOVs of ``length`` frames (the last one may be shorter), encoded through
    ``oracle`` in order; costs are recorded with ``lam`` for comparison with :func:`plan_rd`."""
    if n_frames < 1 or length < 1:
        raise ValueError("plan_fixed needs n_frames >= 1 and length >= 1")
    govs: list[GovPlan] = []
    decisions: list[Decision] = []
    for key in range(0, n_frames, length):
        c_key = oracle.key(key).cost(lam)
        decisions.append(Decision(key, "key", "first" if key == 0 else "fixed", None, None, c_key))
        res = tuple(range(key + 1, min(key + length, n_frames)))
        for i in res:
            c = oracle.residual(i, key).cost(lam)
            decisions.append(Decision(i, "residual", "fixed", None, c_key, c))
        govs.append(GovPlan(key, res))
    return Plan(tuple(govs), tuple(decisions))


def govs_from_keys(n_frames: int, keys: tuple[int, ...] | list[int]) -> tuple[GovPlan, ...]:
    """GOVs from a sorted list of key frames starting at 0 (e.g. to reuse another plan)."""
    ks = list(keys)
    if not ks or ks[0] != 0 or sorted(set(ks)) != ks or ks[-1] >= n_frames:
        raise ValueError("key frames must be sorted, unique, start at 0 and lie below n_frames")
    ends = ks[1:] + [n_frames]
    return tuple(GovPlan(k, tuple(range(k + 1, e))) for k, e in zip(ks, ends))
