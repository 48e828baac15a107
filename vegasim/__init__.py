"""vegasim: a discrete-event simulator of a mobile SoC playing back 3DGS volumetric video.

The package follows the data flow of DESIGN.md: scenario -> scene -> encoder -> network ->
player (DES processes on simulated processors) -> renderer and metrics -> run directory.
Nothing imports upward; :mod:`vegasim.core` (the DES kernel) imports nothing of the rest.
"""

__version__ = "0.1.0"
