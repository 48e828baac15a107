"""Scheduling policies, registered by name.

Built-in policies map to lazy ``"module:attr"`` strings, so that importing the registry
imports no policy; installed packages add theirs through the entry-point group
``vegasim.policies`` (``name = "package.module:Class"``). A policy needs no registration to
be used from Python: :func:`get_policy` (and ``run_scenario(..., policy=...)``) take a
policy class or instance as well as a name. A policy class is a frozen dataclass whose fields
are its knobs (``player.policy_params`` sets them), usually a :class:`PolicyBase` subclass
with ``decide(view, state)`` (see :mod:`vegasim.policies.base`; :func:`check_policy` runs
the contract checks on one; docs/policies.md shows a complete one).

=============  ==============================================================================
``vega``       the paper's §6.3 greedy by Eq. 8 priority
``random``     the paper's baseline: random order, same budgets and rule
``all``        Vega (Base): everything, every frame, Base placement, no deadline
``optimal``    exact two-budget knapsack (grid DP) for the largest Σ prio: the greedy's bound
``dyn-only``   ablation: ``dyn + δ·age``
``prox-only``  ablation: ``prox + δ·age``
``critical``   ours: Eq. 8 order, budgets from observed latencies, MLP/NPU critical path
``oracle``     an instrument: the greedy on the true image error removed per ms (rendering runs)
=============  ==============================================================================
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping
from importlib.metadata import entry_points
from typing import Any, cast

from ..errors import UserError
from .base import (
    REUSE,
    Decision,
    ErrorProbe,
    ObjectView,
    Policy,
    PolicyBase,
    PolicyError,
    View,
    needs_probe,
    require_rendering,
    validate_decision,
)
from .check import TableProbe, build_view, check_policy, object_view

__all__ = [
    "REGISTRY",
    "ENTRY_POINT_GROUP",
    "list_policies",
    "get_policy",
    "describe_policy",
    "Decision",
    "ErrorProbe",
    "ObjectView",
    "Policy",
    "PolicyBase",
    "PolicyError",
    "View",
    "REUSE",
    "validate_decision",
    "needs_probe",
    "require_rendering",
    "TableProbe",
    "check_policy",
    "build_view",
    "object_view",
]

ENTRY_POINT_GROUP = "vegasim.policies"

REGISTRY: dict[str, str] = {
    "vega": "vegasim.policies.greedy:VegaPolicy",
    "random": "vegasim.policies.random:RandomPolicy",
    "all": "vegasim.policies.all:AllPolicy",
    "optimal": "vegasim.policies.optimal:OptimalPolicy",
    "dyn-only": "vegasim.policies.greedy:DynOnlyPolicy",
    "prox-only": "vegasim.policies.greedy:ProxOnlyPolicy",
    "critical": "vegasim.policies.critical:CriticalPathPolicy",
    "oracle": "vegasim.policies.oracle:OraclePolicy",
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
        loaded: type = getattr(importlib.import_module(mod), attr)
        return loaded
    except (ImportError, AttributeError) as e:
        raise UserError(
            f"policy {name!r} points at {target!r}, which cannot be loaded ({e})",
            where="player.policy",
        ) from None


def describe_policy(name: str) -> str:
    """The first line of policy ``name``'s class docstring (what reports print beside it)."""
    target = REGISTRY.get(name) or _entry_points().get(name)
    if target is None:
        raise UserError(
            f"unknown policy {name!r}; valid names: {', '.join(list_policies())}",
            where="player.policy",
        )
    doc = (_load(target, name).__doc__ or "").strip()
    return doc.splitlines()[0].rstrip(".") if doc else "(no description)"


def get_policy(policy: str | type | Any, params: Mapping[str, Any] | None = None) -> Policy:
    """An instance of a policy with knobs ``params``. ``policy`` is a registered name, a
    policy class (instantiated with ``params``) or an instance (used as it is; ``params``
    must then be empty). An unknown name or knob is a one-line :class:`UserError` listing the
    valid ones."""
    params = dict(params or {})
    if isinstance(policy, str):
        target = REGISTRY.get(policy) or _entry_points().get(policy)
        if target is None:
            raise UserError(
                f"unknown policy {policy!r}; valid names: {', '.join(list_policies())}",
                where="player.policy",
            )
        cls, label = _load(target, policy), f"{policy!r}"
    elif isinstance(policy, type):
        cls, label = policy, f"{getattr(policy, 'name', policy.__name__)!r}"
    else:
        if params:
            raise UserError(
                f"policy {getattr(policy, 'name', type(policy).__name__)!r} is an instance: "
                "set its knobs when you build it, not through player.policy_params",
                where="player.policy_params",
            )
        _check_callables(policy, type(policy).__name__)
        return cast(Policy, policy)
    if dataclasses.is_dataclass(cls):
        knobs = [f.name for f in dataclasses.fields(cls) if f.init]
        bad = [k for k in params if k not in knobs]
        if bad:
            raise UserError(
                f"policy {label} has no knob(s) {', '.join(bad)}; knobs: {', '.join(knobs) or 'none'}",
                where="player.policy_params",
            )
    try:
        instance = cls(**params)
    except (TypeError, ValueError) as e:
        raise UserError(f"policy {label}: {e}", where="player.policy_params") from None
    _check_callables(instance, label)
    return cast(Policy, instance)


def _check_callables(policy: Any, label: str) -> None:
    for need in ("decide", "initialize_state"):
        if not callable(getattr(policy, need, None)):
            raise UserError(f"policy {label} has no {need}()", where="player.policy")
