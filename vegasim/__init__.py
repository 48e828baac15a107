"""vegasim: a discrete-event simulator of a mobile SoC playing back 3DGS volumetric video.

The package follows the data flow that docs/architecture.md draws: scenario -> scene ->
encoder -> network -> player (DES processes on simulated processors) -> renderer and metrics
-> run directory. Nothing imports upward; :mod:`vegasim.core` (the DES kernel) imports
nothing of the rest, and :mod:`vegasim.resources` only the kernel. Both are re-exported here,
as SimPy's package does, so that a model needs one import.
"""

from .core import (
    AllOf,
    AnyOf,
    EmptySchedule,
    Environment,
    Event,
    Interrupt,
    Process,
    SimulationError,
    Timeout,
)
from .resources import (
    FifoQueue,
    PriorityQueue,
    PriorityRequest,
    PriorityResource,
    Request,
    Resource,
    ResourceObserver,
)

__version__ = "0.1.0"

__all__ = [
    "AllOf",
    "AnyOf",
    "EmptySchedule",
    "Environment",
    "Event",
    "FifoQueue",
    "Interrupt",
    "PriorityQueue",
    "PriorityRequest",
    "PriorityResource",
    "Process",
    "Request",
    "Resource",
    "ResourceObserver",
    "SimulationError",
    "Timeout",
    "__version__",
]
