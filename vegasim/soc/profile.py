"""Device profiles: processors, latency models and power figures, read from TOML.

A profile is data (``vegasim/soc/profiles/<name>.toml``), each number with a comment saying
where it came from. It is parsed into frozen records and validated before anything runs:
unknown keys, unknown tasks or features, a task with no model on a processor a configuration
needs, and models that predict negative latencies on the sizes they will see are errors. Every
number must be finite and within a range the simulation can hold: at most
:data:`MAX_FIXED_MS` per task and :data:`MAX_COEF_MS` per unit of a feature (a model that
predicts days per task would carry simulated time past what it can represent exactly),
powers up to 1 kW, up to 64 lanes.

Layout::

    name = "galaxy-s24"
    description = "..."
    [processors.cpu]   kind = "cpu", lanes = 1, idle_w, active_w, jitter_sigma
    [thermal]          tau_s, threshold, slope, min_speed      (off unless the run enables it)
    [tasks.<task>.<processor>]   a_ms = ..., <feature> = <ms per unit>, ...
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..errors import UserError
from .latency import FEATURES, LatencyModel

PROFILE_DIR = Path(__file__).parent / "profiles"

TASKS: Mapping[str, str] = MappingProxyType(
    {
        "reconstruct": "rebuild an object's non-colour attributes for the frame (key or residual)",
        "gov_switch": "load a new GOV's big hash and MLP when a GOV starts",
        "cull": "object-level early culling: bounding boxes against the six frustum planes",
        "hash": "multi-resolution hash lookup of an object's Gaussians",
        "mlp": "MLP inference from the embeddings to colours",
        "sort": "depth sort of an object's Gaussians",
        "raster": "projection and alpha blending of every visible object",
    }
)
ProcessorKind = Literal["cpu", "gpu", "npu", "dsp"]


MAX_FIXED_MS = 60_000.0
"""Largest fixed cost ``a_ms`` of a latency model (a minute per task)."""
MAX_COEF_MS = 1.0
"""Largest cost per unit of a feature (a millisecond per Gaussian, pixel or byte)."""
Watts = Annotated[float, Field(ge=0, le=1000)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ProcessorSpec(_Strict):
    """One processor of a device."""

    kind: ProcessorKind
    lanes: Annotated[int, Field(gt=0, le=64)] = 1
    idle_w: Watts
    active_w: Watts
    jitter_sigma: Annotated[float, Field(ge=0, le=1)] = 0.0


class ThermalSpec(_Strict):
    """First-order thermal model (used only when a run enables it).

    A heat state ``h`` follows utilisation with time constant ``tau_s``
    (``dh/dt = (u − h)/tau_s``, h in [0, 1]); past ``threshold`` the processor's speed drops
    linearly, ``speed = max(min_speed, 1 − slope·(h − threshold))``.
    """

    tau_s: Annotated[float, Field(ge=1e-3, le=1e6)] = 20.0
    threshold: Annotated[float, Field(ge=0, le=1)] = 0.6
    slope: Annotated[float, Field(ge=0, le=1e3)] = 1.0
    min_speed: Annotated[float, Field(gt=0, le=1)] = 0.5


class _RawProfile(_Strict):
    name: str
    description: str = ""
    processors: dict[str, ProcessorSpec]
    thermal: ThermalSpec = ThermalSpec()
    tasks: dict[str, dict[str, dict[str, float]]]


@dataclass(frozen=True)
class DeviceProfile:
    """A validated device: processors, thermal model and latency models by (task, processor)."""

    name: str
    description: str
    processors: Mapping[str, ProcessorSpec]
    thermal: ThermalSpec
    models: Mapping[tuple[str, str], LatencyModel]
    source: str = ""

    def model(self, task: str, processor: str) -> LatencyModel:
        """The latency model of ``task`` on ``processor``; a missing pair is a UserError."""
        try:
            return self.models[(task, processor)]
        except KeyError:
            have = sorted(p for t, p in self.models if t == task)
            raise UserError(
                f"no latency model for task {task!r} on {processor!r} (it has: {', '.join(have) or 'none'})",
                where=self.source or self.name,
            ) from None

    def has(self, task: str, processor: str) -> bool:
        return (task, processor) in self.models

    def summary(self) -> str:
        """One line: processors and the Base-frame task ranking hint."""
        procs = ", ".join(f"{n} ({p.kind}, {p.active_w:g} W)" for n, p in self.processors.items())
        return f"{self.name}: {procs}. {self.description}"


HOST = "host"
"""The profile ``vegasim calibrate --host`` measures on this machine (kept in the cache)."""


def host_profile_path() -> Path:
    """Where the measured ``host`` profile lives: ``cache_dir("profiles")/host.toml``."""
    from ..cache import cache_dir

    return cache_dir("profiles") / f"{HOST}.toml"


def list_profiles() -> list[str]:
    """Names of the shipped device profiles (and ``host`` once it has been measured)."""
    names = sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))
    if HOST not in names and host_profile_path().exists():
        names.append(HOST)
    return names


def load_profile(name_or_path: str | Path) -> DeviceProfile:
    """Load a shipped profile by name, or a profile TOML by path."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        p = PROFILE_DIR / f"{name_or_path}.toml"
        if not p.exists() and str(name_or_path) == HOST:
            p = host_profile_path()
            if not p.exists():
                raise UserError(
                    "no host profile yet: run `vegasim calibrate --host` to measure this machine",
                    where="device",
                )
        if not p.exists():
            raise UserError(
                f"unknown device {name_or_path!r}; valid names: {', '.join(list_profiles())}",
                where="device",
            )
    if not p.exists():
        raise UserError("file not found", where=str(p))
    if not p.is_file():
        raise UserError(
            "is a folder, expected a device profile TOML" if p.is_dir() else "not a regular file",
            where=str(p),
        )
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"not valid TOML ({e})", where=str(p)) from None
    except UnicodeDecodeError:
        raise UserError("not a text file (a device profile is TOML)", where=str(p)) from None
    except OSError as e:
        raise UserError(f"cannot read ({e.strerror or e})", where=str(p)) from None
    return parse_profile(data, str(p))


def parse_profile(data: dict[str, Any], where: str) -> DeviceProfile:
    """Validate raw profile data (as read from TOML); errors name ``where`` and the key."""
    try:
        raw = _RawProfile.model_validate(data)
    except ValidationError as e:
        err = e.errors(include_url=False)[0]
        loc = ".".join(str(x) for x in err["loc"])
        msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"]
        got = err.get("input")
        if (
            err["type"] != "extra_forbidden"
            and isinstance(got, (int, float, str))
            and not isinstance(got, bool)
        ):
            msg += f" (got {got!r})"
        raise UserError(f"{loc}: {msg}", where=where) from None
    models: dict[tuple[str, str], LatencyModel] = {}
    for task, per_proc in raw.tasks.items():
        if task not in TASKS:
            raise UserError(f"tasks.{task}: unknown task; known: {', '.join(TASKS)}", where=where)
        for proc, table in per_proc.items():
            key = f"tasks.{task}.{proc}"
            if proc not in raw.processors:
                raise UserError(f"{key}: no processor {proc!r} in [processors]", where=where)
            table = dict(table)
            if "a_ms" not in table:
                raise UserError(f"{key}.a_ms: missing (the fixed cost in ms)", where=where)
            a = table.pop("a_ms")
            unknown = set(table) - set(FEATURES)
            if unknown:
                raise UserError(
                    f"{key}: unknown feature(s) {', '.join(sorted(unknown))}; known: {', '.join(FEATURES)}",
                    where=where,
                )
            bad = [k for k, v in [("a_ms", a), *table.items()] if not math.isfinite(v) or v < 0]
            if bad:
                raise UserError(f"{key}.{bad[0]}: must be a finite number >= 0", where=where)
            if a > MAX_FIXED_MS:
                raise UserError(
                    f"{key}.a_ms: {a:g} ms is more than {MAX_FIXED_MS:g} ms per task", where=where
                )
            big = [k for k, v in table.items() if v > MAX_COEF_MS]
            if big:
                raise UserError(
                    f"{key}.{big[0]}: {table[big[0]]:g} ms per unit is more than {MAX_COEF_MS:g}",
                    where=where,
                )
            models[(task, proc)] = LatencyModel(a, table, task=task, processor=proc)
    if not any(p.kind == "gpu" for p in raw.processors.values()):
        raise UserError(
            "processors: a device needs a GPU (the final raster runs on it)", where=where
        )
    return DeviceProfile(
        raw.name,
        raw.description,
        MappingProxyType(dict(raw.processors)),
        raw.thermal,
        MappingProxyType(models),
        where,
    )
