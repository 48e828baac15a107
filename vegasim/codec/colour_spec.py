"""The colour codec's shapes and stored models, in numpy alone: what a player needs to decode.

:class:`GridSpec` (one hash grid, :mod:`vegasim.codec.hashgrid` has the layout),
:class:`MLPSpec` (the colour MLP, :mod:`vegasim.codec.mlp`), :class:`ColourSpec` (both grids
and the MLP) and the stored models :class:`KeyColour` and :class:`ResidualColour`. They live
here rather than beside the torch code that trains them so that reading a stream and decoding
its colours (:mod:`vegasim.codec.decode`) never imports torch: that import alone cost about
2.5 CPU-s of every full quickstart run. Their ``torch_*`` views import torch when training
asks for them. :mod:`vegasim.codec.hashgrid`, :mod:`vegasim.codec.mlp` and
:mod:`vegasim.codec.colour` re-export every name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ..errors import UserError

if TYPE_CHECKING:
    import torch

    from .colour_train import TrainStats


@dataclass(frozen=True)
class GridSpec:
    """Shape of one multi-resolution hash grid (see the module docstring)."""

    levels: int = 16
    features: int = 2
    log2_table: int = 19
    base_resolution: int = 16
    finest_resolution: int = 2048

    def __post_init__(self) -> None:
        if self.levels < 1 or self.features < 1:
            raise ValueError("GridSpec needs at least one level and one feature")
        if not 1 <= self.base_resolution <= self.finest_resolution:
            raise ValueError("GridSpec needs 1 <= base_resolution <= finest_resolution")
        if not 1 <= self.log2_table <= 30:
            raise ValueError("GridSpec.log2_table must lie in 1..30")

    @property
    def table_size(self) -> int:
        """T, the entries of one hashed level."""
        return 1 << self.log2_table

    @property
    def growth(self) -> float:
        """Per-level growth factor b (1 for a single level)."""
        if self.levels == 1:
            return 1.0
        lo, hi = math.log(self.base_resolution), math.log(self.finest_resolution)
        return math.exp((hi - lo) / (self.levels - 1))

    @property
    def resolutions(self) -> tuple[int, ...]:
        """N_l = floor(N_min · b^l) per level. The 1e-9 guards against b^(L-1) landing a hair
        under N_max in floating point (it lands a hair over with the defaults)."""
        b = self.growth
        return tuple(
            int(math.floor(self.base_resolution * b**lvl + 1e-9)) for lvl in range(self.levels)
        )

    @property
    def dense(self) -> tuple[bool, ...]:
        """Whether each level is stored densely ((N_l + 1)^3 <= T)."""
        return tuple((r + 1) ** 3 <= self.table_size for r in self.resolutions)

    @property
    def sizes(self) -> tuple[int, ...]:
        """Entries per level: (N_l + 1)^3 when dense, else T."""
        return tuple(
            (r + 1) ** 3 if d else self.table_size for r, d in zip(self.resolutions, self.dense)
        )

    @property
    def offsets(self) -> tuple[int, ...]:
        """Start row of each level in the flattened table."""
        return tuple(int(x) for x in np.concatenate([[0], np.cumsum(self.sizes)[:-1]]))

    @property
    def n_entries(self) -> int:
        """P, the rows of the flattened table."""
        return int(sum(self.sizes))

    @property
    def n_params(self) -> int:
        """P · F parameters."""
        return self.n_entries * self.features

    @property
    def embedding_dim(self) -> int:
        """L · F, the width of the embedding."""
        return self.levels * self.features

    @property
    def nbytes(self) -> int:
        """Stored size in bytes (fp16 entries)."""
        return self.n_params * 2

    def same_levels(self, other: GridSpec) -> bool:
        """Whether two grids share level structure (so their embeddings add elementwise)."""
        return (self.levels, self.features, self.resolutions) == (
            other.levels,
            other.features,
            other.resolutions,
        )

    def level_arrays(self) -> dict[str, np.ndarray]:
        """Per-level metadata as arrays (what the numba kernels take): ``res`` int64 [L],
        ``dense`` bool [L], ``offset`` int64 [L]."""
        return {
            "res": np.array(self.resolutions, np.int64),
            "dense": np.array(self.dense, np.bool_),
            "offset": np.array(self.offsets, np.int64),
        }


# -- normalisation -----------------------------------------------------------------------
def check_aabb(aabb) -> np.ndarray:
    """The box as float32 [2, 3] (lo, hi); raises ``ValueError`` unless hi > lo on every axis."""
    box = np.asarray(aabb, dtype=np.float32).reshape(2, 3)
    if not np.isfinite(box).all() or (box[1] <= box[0]).any():
        raise ValueError(f"aabb must be finite with hi > lo on every axis, got {box.tolist()}")
    return box


SH_DIM = 16  # degree-3 SH: (3 + 1)^2 basis values
Activation = Literal["sigmoid", "relu"]


@dataclass(frozen=True)
class MLPSpec:
    """Shape of the colour MLP."""

    n_embedding: int = 32
    hidden: int = 64
    layers: int = 2
    n_out: int = 3
    activation: Activation = "relu"

    def __post_init__(self) -> None:
        if min(self.n_embedding, self.hidden, self.layers, self.n_out) < 1:
            raise ValueError("MLPSpec sizes must be positive")
        if self.activation not in ("sigmoid", "relu"):
            raise ValueError(f"MLPSpec.activation must be sigmoid or relu, got {self.activation!r}")

    @property
    def n_in(self) -> int:
        """Input width: embedding plus the 16 SH direction values."""
        return self.n_embedding + SH_DIM

    @property
    def shapes(self) -> list[tuple[int, int]]:
        """(in, out) of each layer, first to last."""
        dims = [self.n_in] + [self.hidden] * self.layers + [self.n_out]
        return list(zip(dims[:-1], dims[1:]))

    @property
    def names(self) -> list[str]:
        """Parameter names in order: w0, b0, w1, b1, ..."""
        return [f"{k}{i}" for i in range(len(self.shapes)) for k in ("w", "b")]

    @property
    def n_params(self) -> int:
        """Weights plus biases (7,491 for 48 -> 64 -> 64 -> 3)."""
        return sum(i * o + o for i, o in self.shapes)

    @property
    def nbytes(self) -> int:
        """Stored size in bytes (fp32)."""
        return self.n_params * 4


@dataclass(frozen=True)
class ColourSpec:
    """Shapes of the codec: the big and tiny grids (same levels) and the MLP."""

    big: GridSpec = GridSpec()
    tiny: GridSpec = GridSpec(log2_table=11)
    mlp: MLPSpec = MLPSpec()

    def __post_init__(self) -> None:
        if not self.big.same_levels(self.tiny):
            raise ValueError("big and tiny grids must share levels, features and resolutions")
        if self.mlp.n_embedding != self.big.embedding_dim:
            raise ValueError("MLP input width must equal the grid's L*F")

    @classmethod
    def from_config(cls, cfg: Any) -> ColourSpec:
        """From an :class:`vegasim.scenario_tables.EncoderConfig` (its defaults are the paper's sizes)."""
        grid = dict(
            levels=cfg.levels,
            features=cfg.features,
            base_resolution=cfg.base_resolution,
            finest_resolution=cfg.finest_resolution,
        )
        try:
            big = GridSpec(log2_table=cfg.big_log2_table, **grid)
            tiny = GridSpec(log2_table=cfg.tiny_log2_table, **grid)
            net = MLPSpec(
                n_embedding=big.embedding_dim, hidden=cfg.mlp_hidden, layers=cfg.mlp_layers
            )
        except ValueError as e:
            raise UserError(str(e), where="encoder") from None
        return cls(big, tiny, net)

    @property
    def big_nbytes(self) -> int:
        """Bytes of one big table (fp16): 24,395,700 with the defaults."""
        return self.big.nbytes

    @property
    def tiny_nbytes(self) -> int:
        """Bytes of one tiny table (fp16): 131,072 (0.125 MiB) with the defaults."""
        return self.tiny.nbytes

    @property
    def mlp_nbytes(self) -> int:
        """Bytes of the MLP (fp32): 29,964 with the defaults."""
        return self.mlp.nbytes

    def to_dict(self) -> dict[str, Any]:
        """Plain data for a stream manifest."""
        return {"big": asdict(self.big), "tiny": asdict(self.tiny), "mlp": asdict(self.mlp)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ColourSpec:
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(GridSpec(**d["big"]), GridSpec(**d["tiny"]), MLPSpec(**d["mlp"]))
        except (KeyError, TypeError, ValueError) as e:
            raise UserError(f"bad colour codec parameters ({e})", where="manifest codec") from None


def _check_array(d: Mapping[str, np.ndarray], name: str, shape: tuple, dtype) -> np.ndarray:
    if name not in d:
        raise UserError(f"missing tensor {name!r}", where="colour tensors")
    a = np.asarray(d[name])
    if a.shape != shape:
        raise UserError(f"{name!r} has shape {a.shape}, expected {shape}", where="colour tensors")
    return np.ascontiguousarray(a, dtype=dtype)


@dataclass(frozen=True, eq=False)
class KeyColour:
    """A key frame's colour model: big table (fp16, as stored), MLP (fp32), box, and the
    activation ranges the int8 MLP is calibrated with."""

    big_table: np.ndarray  # [P, F] float16
    mlp: dict[str, np.ndarray]  # w0 [48, 64], b0 [64], ... float32
    aabb: np.ndarray  # [2, 3] float32 (lo, hi)
    act_range: np.ndarray  # [layers + 3, 2] float32 (min, max): emb, dir SH, hiddens, logits
    stats: TrainStats | None = field(default=None, compare=False)

    def tensors(self) -> dict[str, np.ndarray]:
        """Named arrays for safetensors: ``big_table`` fp16 [P, F], ``mlp.<name>`` fp32,
        ``aabb`` fp32 [2, 3], ``mlp_act_range`` fp32 (int8 calibration, 40 bytes)."""
        out = {"big_table": self.big_table, "aabb": self.aabb, "mlp_act_range": self.act_range}
        out.update({f"mlp.{k}": v for k, v in self.mlp.items()})
        return out

    @classmethod
    def from_tensors(cls, spec: ColourSpec, d: Mapping[str, np.ndarray]) -> KeyColour:
        """Inverse of :meth:`tensors`, checked against ``spec``."""
        big = _check_array(d, "big_table", (spec.big.n_entries, spec.big.features), np.float16)
        mlp = {}
        for i, (n_in, n_out) in enumerate(spec.mlp.shapes):
            mlp[f"w{i}"] = _check_array(d, f"mlp.w{i}", (n_in, n_out), np.float32)
            mlp[f"b{i}"] = _check_array(d, f"mlp.b{i}", (n_out,), np.float32)
        aabb = _check_array(d, "aabb", (2, 3), np.float32)
        rng = _check_array(d, "mlp_act_range", (spec.mlp.layers + 3, 2), np.float32)
        try:
            check_aabb(aabb)
        except ValueError as e:
            raise UserError(str(e), where="colour tensors 'aabb'") from None
        return cls(big, mlp, aabb, rng)

    @cached_property
    def table_f32(self) -> np.ndarray:
        """The stored table as float32 [P, F], converted once and shared by every decoder of
        this key colour (left writeable, as the lookup kernels are compiled for; nothing
        writes it)."""
        return np.ascontiguousarray(self.big_table, np.float32)

    @cached_property
    def torch_table(self) -> torch.Tensor:
        """The stored (fp16-rounded) table as fp32 torch [P, F] (for training)."""
        import torch

        return torch.from_numpy(self.big_table.astype(np.float32))

    @cached_property
    def torch_mlp(self) -> dict[str, torch.Tensor]:
        """The MLP parameters as torch tensors (for training)."""
        import torch

        return {k: torch.from_numpy(v.copy()) for k, v in self.mlp.items()}


@dataclass(frozen=True, eq=False)
class ResidualColour:
    """A residual frame's colour model: the tiny table (fp16, as stored)."""

    tiny_table: np.ndarray  # [P_tiny, F] float16
    stats: TrainStats | None = field(default=None, compare=False)

    def tensors(self) -> dict[str, np.ndarray]:
        """Named arrays for safetensors: ``tiny_table`` fp16 [P_tiny, F]."""
        return {"tiny_table": self.tiny_table}

    @classmethod
    def from_tensors(cls, spec: ColourSpec, d: Mapping[str, np.ndarray]) -> ResidualColour:
        """Inverse of :meth:`tensors`, checked against ``spec``."""
        shape = (spec.tiny.n_entries, spec.tiny.features)
        return cls(_check_array(d, "tiny_table", shape, np.float16))

    @cached_property
    def torch_table(self) -> torch.Tensor:
        """The stored (fp16-rounded) table as fp32 torch [P_tiny, F] (for training)."""
        import torch

        return torch.from_numpy(self.tiny_table.astype(np.float32))
