"""Scenario overrides for a codec small enough to encode a reduced scene in seconds: what the
tests' tiny streams share. The encoder's own keys only; a test adds its scene size, its
resolution and what it measures."""

from __future__ import annotations

TINY_CODEC: dict[str, object] = {
    "encoder.key_iters": 20,
    "encoder.residual_iters": 4,
    "encoder.gov": "fixed",  # fixed GOVs: a test knows which frames are key frames
    "encoder.gov_length": 3,
    "encoder.dyn_iters": 2,
    "encoder.rig_width": 64,
    "encoder.dyn_width": 64,
    "encoder.rd_views": 2,
    "encoder.quality_views": 1,
    "encoder.batch": 8192,
    "encoder.levels": 8,
    "encoder.finest_resolution": 256,
    "encoder.big_log2_table": 14,
    "encoder.tiny_log2_table": 8,
    "encoder.mlp_hidden": 32,
}
