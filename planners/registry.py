"""Planners by name: ``planners.make("idm")``; more register as they land."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from planners.base import Planner

_FACTORIES: dict[str, Callable[..., Planner]] = {}


def register(name: str, factory: Callable[..., Planner]) -> None:
    """Make ``factory(**overrides)`` constructible as ``make(name, **overrides)``.

    Raises:
        ValueError: if ``name`` is taken.
    """
    if name in _FACTORIES:
        raise ValueError(f"planner {name!r} is already registered")
    _FACTORIES[name] = factory


def names() -> list[str]:
    """Registered planner names, sorted."""
    return sorted(_FACTORIES)


def make(name: str, **overrides: Any) -> Planner:
    """Construct the planner registered as ``name`` with keyword overrides.

    Raises:
        ValueError: unknown name (listing the known ones).
    """
    if name not in _FACTORIES:
        raise ValueError(f"unknown planner {name!r}; known planners: {names()}")
    return _FACTORIES[name](**overrides)
