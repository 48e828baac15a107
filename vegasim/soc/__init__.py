"""The simulated SoC: processors, latency models, device profiles and configurations."""

from .configs import BASE_PLACEMENT, CONFIGS, ProcessorConfig, get_config, processor_config
from .device import Device, build_device
from .latency import FEATURES, Jitter, LatencyModel, n_log2_n
from .processor import Processor
from .profile import TASKS, DeviceProfile, list_profiles, load_profile

__all__ = [
    "BASE_PLACEMENT",
    "CONFIGS",
    "ProcessorConfig",
    "get_config",
    "processor_config",
    "Device",
    "build_device",
    "FEATURES",
    "Jitter",
    "LatencyModel",
    "n_log2_n",
    "Processor",
    "TASKS",
    "DeviceProfile",
    "list_profiles",
    "load_profile",
]
