"""Scheduling policies, registered by name (STYLE.md §5).

Built-in policies map to lazy ``"module:attr"`` strings, so that importing the registry
imports no policy; third parties add theirs through the entry-point group
``vegasim.policies`` (``name = "package.module:Class"``). A policy class is a dataclass whose
fields are its knobs (``player.policy_params`` sets them) with ``initialize_state(seed)`` and
``decide(view, state)`` (see :mod:`vegasim.policies.base`).

=============  ==============================================================================
``vega``       the paper's §6.3 greedy by Eq. 8 priority
``random``     the paper's baseline: random order, same budgets and rule
``all``        Vega (Base): everything, every frame, Base placement, no deadline
``optimal``    exact two-budget knapsack (grid DP) for the largest Σ prio: the greedy's bound
``dyn-only``   ablation: ``dyn + δ·age``
``prox-only``  ablation: ``prox + δ·age``
``critical``   ours: Eq. 8 order, budgets from observed latencies, MLP/NPU critical path
=============  ==============================================================================
"""

from __future__ import annotations

import dataclasses
import importlib
from importlib.metadata import entry_points
from typing import Any, Mapping

from ..errors import UserError
from .base import REUSE, Decision, ObjectView, Policy, PolicyError, View, validate_decision

__all__ = [
    "REGISTRY", "ENTRY_POINT_GROUP", "list_policies", "get_policy", "Decision", "ObjectView",
    "Policy", "PolicyError", "View", "REUSE", "validate_decision",
]

ENTRY_POINT_GROUP = "vegasim.policies"

REGISTRY: dict[str, str] = {
    "vega": "vegasim.policies.vega:VegaPolicy",
    "random": "vegasim.policies.random:RandomPolicy",
    "all": "vegasim.policies.all:AllPolicy",
    "optimal": "vegasim.policies.optimal:OptimalPolicy",
    "dyn-only": "vegasim.policies.dyn_only:DynOnlyPolicy",
    "prox-only": "vegasim.policies.prox_only:ProxOnlyPolicy",
    "critical": "vegasim.policies.critical:CriticalPathPolicy",
}


def _entry_points() -> dict[str, str]:
    try:
        eps = entry_points(group=ENTRY_POINT_GROUP)
    except Exception:  # a broken third-party distribution must not break the built-ins
        return {}
    return {ep.name: ep.value for ep in eps}


def list_policies() -> list[str]:
    """Every registered policy name: built-ins, then third-party ones."""
    extra = [n for n in sorted(_entry_points()) if n not in REGISTRY]
    return list(REGISTRY) + extra


def _load(target: str, name: str) -> type:
    mod, _, attr = target.partition(":")
    try:
        return getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as e:
        raise UserError(f"policy {name!r} points at {target!r}, which cannot be loaded ({e})",
                        where="player.policy") from None


def describe_policy(name: str) -> str:
    """The first line of policy ``name``'s class docstring (what reports print beside it)."""
    target = REGISTRY.get(name) or _entry_points().get(name)
    if target is None:
        raise UserError(f"unknown policy {name!r}; valid names: {', '.join(list_policies())}",
                        where="player.policy")
    doc = (_load(target, name).__doc__ or "").strip()
    return doc.splitlines()[0].rstrip(".") if doc else "(no description)"


def get_policy(name: str, params: Mapping[str, Any] | None = None) -> Policy:
    """An instance of policy ``name`` with knobs ``params``; an unknown name or knob is a
    one-line :class:`UserError` listing the valid ones."""
    target = REGISTRY.get(name) or _entry_points().get(name)
    if target is None:
        raise UserError(f"unknown policy {name!r}; valid names: {', '.join(list_policies())}",
                        where="player.policy")
    cls = _load(target, name)
    params = dict(params or {})
    if dataclasses.is_dataclass(cls):
        knobs = [f.name for f in dataclasses.fields(cls) if f.init]
        bad = [k for k in params if k not in knobs]
        if bad:
            raise UserError(f"policy {name!r} has no knob(s) {', '.join(bad)}; knobs: {', '.join(knobs) or 'none'}",
                            where="player.policy_params")
    try:
        policy = cls(**params)
    except (TypeError, ValueError) as e:
        raise UserError(f"policy {name!r}: {e}", where="player.policy_params") from None
    for need in ("decide", "initialize_state"):
        if not callable(getattr(policy, need, None)):
            raise UserError(f"policy {name!r} ({target}) has no {need}()", where="player.policy")
    return policy
