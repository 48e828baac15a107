"""Processor configurations (paper Table 2): which processors each task may use.

In every configuration the final raster runs on the GPU, and culling, reconstruction and GOV
switches run on the CPU. Hash and sort go where the policy assigns them among the allowed
processors. The MLP runs on the NPU where the configuration has one; otherwise on the
processor that ran the object's hash (so a policy's CPU/GPU time estimate includes it).

``BASE_PLACEMENT`` is how "Vega (Base)" renders every Gaussian (Table 1): hash and sort on the
GPU, MLP on the NPU, raster on the GPU.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from ..errors import UserError


@dataclass(frozen=True)
class ProcessorConfig:
    """Allowed processors per task; ``mlp = ()`` means "on the processor that ran the hash"."""

    name: str
    description: str
    allowed: Mapping[str, tuple[str, ...]]

    @property
    def compute_processors(self) -> tuple[str, ...]:
        """Processors a policy may assign an object's hash and sort to."""
        return self.allowed["hash"]

    @property
    def mlp_on_npu(self) -> bool:
        return self.allowed["mlp"] == ("npu",)

    def mlp_processor(self, hash_processor: str) -> str:
        """Where the MLP of an object whose hash ran on ``hash_processor`` runs."""
        return "npu" if self.mlp_on_npu else hash_processor


def _cfg(name: str, description: str, compute: tuple[str, ...], mlp: tuple[str, ...]) -> ProcessorConfig:
    allowed = {
        "reconstruct": ("cpu",),
        "gov_switch": ("cpu",),
        "cull": ("cpu",),
        "hash": compute,
        "sort": compute,
        "mlp": mlp,
        "raster": ("gpu",),
    }
    return ProcessorConfig(name, description, MappingProxyType(allowed))


CONFIGS: Mapping[str, ProcessorConfig] = MappingProxyType(
    {
        "cpu": _cfg("cpu", "hash, MLP and sort on the CPU; raster on the GPU", ("cpu",), ()),
        "cpu+gpu": _cfg("cpu+gpu", "hash, MLP and sort on CPU or GPU; raster on the GPU", ("cpu", "gpu"), ()),
        "cpu+gpu+npu": _cfg(
            "cpu+gpu+npu", "hash and sort on CPU or GPU, MLP on the NPU; raster on the GPU (Vega's target)",
            ("cpu", "gpu"), ("npu",),
        ),
    }
)

BASE_PLACEMENT: Mapping[str, str] = MappingProxyType({"hash": "gpu", "sort": "gpu", "mlp": "npu", "raster": "gpu"})


def get_config(name: str) -> ProcessorConfig:
    """The configuration called ``name``; an unknown name lists the valid ones."""
    try:
        return CONFIGS[name]
    except KeyError:
        raise UserError(f"unknown configuration {name!r}; valid names: {', '.join(CONFIGS)}", where="device.config") from None
