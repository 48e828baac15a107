"""The Vega encoder and its stream (paper §5).

- :mod:`vegasim.codec.container`: the on-disk stream (manifest + one safetensors chunk per
  GOV), :class:`~vegasim.codec.container.StreamReader` / ``GovData`` for the player
  (:mod:`~vegasim.codec.manifest` and :mod:`~vegasim.codec.quantize` are its parts;
  docs/stream-format.md the format).
- :mod:`vegasim.codec.gov`: GOV planning (greedy rate-distortion, §5.4, or fixed length).
- :mod:`vegasim.codec.dynamicity`: object dynamicity (gradient Eq. 2-4, or displacement).
- :mod:`vegasim.codec.encoder`: the pipeline behind ``vegasim encode`` (caching, cameras,
  summary); :mod:`~vegasim.codec.framecoder` encodes frames into GOVs for the planner;
  :mod:`~vegasim.codec.stream` reads streams back (frames, encoder-only quality, sizes);
  :mod:`~vegasim.codec.ablation` the Fig. 11 ladder.
- :mod:`vegasim.codec.colour` / :mod:`vegasim.codec.decode`: hierarchical colour (§5.2).

Submodules are imported on demand (torch is heavy); ``from vegasim.codec import
StreamReader`` works without importing it.
"""

from __future__ import annotations

from typing import Any

__all__ = ["StreamReader", "StreamWriter", "GovData", "encode_scenario"]


def __getattr__(name: str) -> Any:
    if name in ("StreamReader", "StreamWriter", "GovData"):
        from . import container

        return getattr(container, name)
    if name == "encode_scenario":
        from .encoder import encode_scenario

        return encode_scenario
    raise AttributeError(name)
