"""Planners by name: ``planners.make("idm")``, ``planners.make("mcts-d8", iterations=50)``.

A factory is registered either as a callable or as a ``"module:attribute"`` string that is
imported on first use, so that ``import planners`` stays light (the RL baseline needs torch,
which only the ``rl`` extra installs).

A *wrapper* (``register(name, factory, wrapper=True)``; the safety shield, ``"shield"``) is a
planner whose factory takes the planner it wraps as ``inner=NAME``. Besides
``make("shield", inner="ppo", **overrides)`` it is reachable as a ``+NAME`` suffix:
``make("ppo+shield", **overrides)`` is ``make("shield", inner="ppo", **overrides)``, so the
overrides go to the inner planner, and the suffixed name works wherever a planner name does
(``scripts/simulate.py --planner ppo+shield``, the benchmark's ``--planners``). Suffixed names
are not listed by :func:`names`; :func:`is_known` accepts them.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from planners.base import Planner

_FACTORIES: dict[str, Callable[..., Planner] | str] = {}
_WRAPPERS: set[str] = set()
SUFFIX = "+"
"""Separator of a wrapped name: ``INNER+WRAPPER``."""


def register(name: str, factory: Callable[..., Planner] | str, *,
             wrapper: bool = False) -> None:
    """Make ``factory(**overrides)`` constructible as ``make(name, **overrides)``.

    Args:
        name: the planner's name.
        factory: a callable returning a :class:`Planner`, or its ``"module:attribute"`` path.
        wrapper: the factory takes the planner it wraps as ``inner=NAME``, and ``INNER+name``
            names ``make(name, inner=INNER)`` (module docstring).

    Raises:
        ValueError: if ``name`` is taken or contains ``+``, or ``factory`` is a string
            without a ``:``.
    """
    if name in _FACTORIES:
        raise ValueError(f"planner {name!r} is already registered")
    if SUFFIX in name:
        raise ValueError(f"planner name {name!r} contains {SUFFIX!r}, which separates a "
                         "wrapped planner from its wrapper")
    if isinstance(factory, str) and ":" not in factory:
        raise ValueError(f"factory path {factory!r} of planner {name!r} is not 'module:attribute'")
    _FACTORIES[name] = factory
    if wrapper:
        _WRAPPERS.add(name)


def _split(name: str) -> tuple[str, str] | None:
    """``(inner, wrapper)`` of a name ``INNER+WRAPPER`` with a registered wrapper, else None."""
    inner, sep, outer = name.rpartition(SUFFIX)
    return (inner, outer) if sep and inner and outer in _WRAPPERS else None


def is_known(name: str) -> bool:
    """Whether ``make(name)`` names a planner: registered, or ``INNER+WRAPPER`` of known ones."""
    if name in _FACTORIES:
        return True
    parts = _split(name)
    return parts is not None and is_known(parts[0])


def names() -> list[str]:
    """Registered planner names, sorted."""
    return sorted(_FACTORIES)


def make(name: str, **overrides: Any) -> Planner:
    """Construct the planner registered as ``name`` with keyword overrides.

    ``INNER+WRAPPER`` is ``make(WRAPPER, inner=INNER, **overrides)`` (module docstring).

    Raises:
        ValueError: unknown name (listing the known ones and the wrappers).
    """
    parts = _split(name)
    if name not in _FACTORIES and parts is not None:
        return make(parts[1], inner=parts[0], **overrides)
    if name not in _FACTORIES:
        wrapped = "".join(f", or NAME{SUFFIX}{w} for any of them" for w in sorted(_WRAPPERS))
        raise ValueError(f"unknown planner {name!r}; known planners: {names()}{wrapped}")
    factory = _FACTORIES[name]
    if isinstance(factory, str):
        module, attribute = factory.split(":")
        factory = getattr(importlib.import_module(module), attribute)
    return factory(**overrides)
