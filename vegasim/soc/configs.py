"""Processor configurations (paper Table 2): which processors each task may use.

In every shipped configuration the final raster runs on the GPU, and culling, reconstruction
and GOV switches run on the CPU. Hash and sort go where the policy assigns them among the
allowed processors. The MLP runs on the NPU where the configuration has one; otherwise on the
processor that ran the object's hash (so a policy's CPU/GPU time estimate includes it).

A configuration is data: :func:`processor_config` builds one for any processors a device
profile has (a DSP beside the GPU, a device without an NPU), and the player routes every task
through :meth:`ProcessorConfig.runs_on`, never through a processor's name.

``BASE_PLACEMENT`` is how "Vega (Base)" renders every Gaussian (Table 1): hash and sort on the
GPU, MLP on the NPU, raster on the GPU.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from ..errors import UserError


@dataclass(frozen=True)
class ProcessorConfig:
    """Allowed processors per task. A task whose allowed processors include the one a policy
    placed the object on runs there (hash and sort: their allowed processors are the
    placement set); a task with none (``mlp = ()``) runs where the object was placed too;
    any other task runs on the first processor it names (the serial CPU part, the raster on
    the GPU, the MLP on the NPU)."""

    name: str
    description: str
    allowed: Mapping[str, tuple[str, ...]]

    @property
    def compute_processors(self) -> tuple[str, ...]:
        """Processors a policy may assign an object's hash and sort to."""
        return self.allowed["hash"]

    @property
    def mlp_on_npu(self) -> bool:
        """Whether the MLP runs on the NPU (where the player decodes colours in int8)."""
        return self.allowed["mlp"] == ("npu",)

    def runs_on(self, task: str, placed: str | None = None) -> str:
        """The processor that runs ``task`` of an object placed on ``placed`` (None: a task
        of the whole frame)."""
        allowed = self.allowed[task]
        if placed is not None and (not allowed or placed in allowed):
            return placed
        if not allowed:
            raise ValueError(
                f"configuration {self.name!r}: task {task!r} follows a placement, and has none"
            )
        return allowed[0]

    def own_processor(self, task: str) -> str | None:
        """The processor an object's ``task`` runs on whatever the placement (the NPU for the
        MLP in ``cpu+gpu+npu``), or None where it follows the placement."""
        allowed = self.allowed[task]
        if not allowed or set(allowed) & set(self.compute_processors):
            return None
        return allowed[0]


def processor_config(
    name: str,
    description: str,
    compute: tuple[str, ...],
    mlp: tuple[str, ...] = (),
    *,
    serial: str = "cpu",
    raster: str = "gpu",
) -> ProcessorConfig:
    """A configuration: hash and sort on ``compute`` (the policy picks one per object), the
    MLP on ``mlp`` (empty: with the object's hash), the serial part (reconstruction, GOV
    switch, culling) on ``serial`` and the raster on ``raster``."""
    allowed = {
        "reconstruct": (serial,),
        "gov_switch": (serial,),
        "cull": (serial,),
        "hash": tuple(compute),
        "sort": tuple(compute),
        "mlp": tuple(mlp),
        "raster": (raster,),
    }
    return ProcessorConfig(name, description, MappingProxyType(allowed))


CONFIGS: Mapping[str, ProcessorConfig] = MappingProxyType(
    {
        "cpu": processor_config(
            "cpu", "hash, MLP and sort on the CPU; raster on the GPU", ("cpu",)
        ),
        "cpu+gpu": processor_config(
            "cpu+gpu", "hash, MLP and sort on CPU or GPU; raster on the GPU", ("cpu", "gpu")
        ),
        "cpu+gpu+npu": processor_config(
            "cpu+gpu+npu",
            "hash and sort on CPU or GPU, MLP on the NPU; raster on the GPU (Vega's target)",
            ("cpu", "gpu"),
            ("npu",),
        ),
    }
)

BASE_PLACEMENT: Mapping[str, str] = MappingProxyType(
    {"hash": "gpu", "sort": "gpu", "mlp": "npu", "raster": "gpu"}
)


def get_config(name: str) -> ProcessorConfig:
    """The configuration called ``name``; an unknown name lists the valid ones."""
    try:
        return CONFIGS[name]
    except KeyError:
        raise UserError(
            f"unknown configuration {name!r}; valid names: {', '.join(CONFIGS)}",
            where="device.config",
        ) from None
