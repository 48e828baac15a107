"""A simulated device: a profile's processors built on one DES environment."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..core import Environment
from .configs import ProcessorConfig
from .latency import Jitter, LatencyModel
from .processor import Processor
from .profile import DeviceProfile


@dataclass
class Device:
    """The processors of one run, with the profile and configuration they came from."""

    profile: DeviceProfile
    config: ProcessorConfig
    processors: Mapping[str, Processor]

    def __getitem__(self, name: str) -> Processor:
        return self.processors[name]

    def model(self, task: str, processor: str) -> LatencyModel:
        return self.profile.model(task, processor)

    def estimate_ms(self, task: str, processor: str, **features: float) -> float:
        """The latency model's prediction (what a policy sees: no jitter, no throttling)."""
        return self.profile.model(task, processor).predict_ms(**features)


def build_device(
    env: Environment,
    profile: DeviceProfile,
    config: ProcessorConfig,
    *,
    seed: int,
    jitter: bool = True,
    thermal: bool = False,
) -> Device:
    """Processors for ``profile`` on ``env``; every (task, processor) pair that ``config``
    may use must have a latency model (checked here, before anything runs)."""
    sigmas = {n: p.jitter_sigma for n, p in profile.processors.items()}
    jit = Jitter(sigmas, seed) if jitter else None
    procs = {
        n: Processor(env, n, spec, jitter=jit, thermal=profile.thermal if thermal else None)
        for n, spec in profile.processors.items()
    }
    for task, allowed in config.allowed.items():
        for p in allowed or config.compute_processors:
            profile.model(task, p)  # raises a UserError naming the missing model
    return Device(profile, config, procs)
