"""The Vega encoder and its stream (paper §5).

- :mod:`vegasim.codec.container`: the on-disk stream (manifest + one safetensors chunk per
  GOV), :class:`~vegasim.codec.container.StreamReader` / ``GovData`` for the player.
- :mod:`vegasim.codec.gov`: GOV planning (greedy rate-distortion, §5.4, or fixed length).
- :mod:`vegasim.codec.dynamicity`: object dynamicity (gradient Eq. 2-4, or displacement).
- :mod:`vegasim.codec.encoder`: the pipeline behind ``vegasim encode``.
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
