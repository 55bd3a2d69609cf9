"""Parameter declarations: a parameter's default, unit and description in one place.

The core's parameter dataclasses declare their fields with :func:`parameter` (a value) or
:func:`group` (a nested parameter dataclass, e.g. ``PlantParams.orbit``); the FMU adapters register
their FMI variables from these declarations and the docs quote them, so a default or a unit has
exactly one home. Units use the FMI spelling of ``fmi_adapter.variables.UNITS`` (``"N.m.s"``,
``"A.m2"``; ``"1"`` dimensionless, ``None`` for integers and booleans).

Per-satellite arrays declare their ``shape`` with :data:`N` for the number of satellites, e.g.
``(N,)``, ``(N, 3)``, ``(N, 3, 3)``, and their default as a function of n (``default_for``). Their
descriptions may name the element with ``{j}`` (1-based satellite), ``{axis}`` (x, y, z of the last
index) and ``{k}``/``{l}`` (1-based second and third index).
"""
from __future__ import annotations

import dataclasses
from typing import Callable

N = "n"
"""Stands for the number of satellites in a declared ``shape``."""


def parameter(default=dataclasses.MISSING, unit: str | None = "1", description: str = "", *,
              default_factory=dataclasses.MISSING, shape: tuple = (), default_for: Callable | None = None,
              **metadata) -> dataclasses.Field:
    """A dataclass field carrying ``unit``, ``description``, ``shape`` and ``default_for`` (any
    further ``metadata`` too). ``default_for(n)`` gives the default for n satellites; such a field
    has no dataclass default (the core's callers pass it)."""
    return dataclasses.field(default=default, default_factory=default_factory,
                             metadata={"unit": unit, "description": description, "shape": tuple(shape),
                                       "default_for": default_for, **metadata})


def group(cls, description: str = "") -> dataclasses.Field:
    """A field holding the parameter dataclass ``cls`` (default ``cls()``), whose declared fields
    are parameters of the enclosing one."""
    return dataclasses.field(default_factory=cls, metadata={"group": cls, "description": description})


def declared_as(cls, name: str, description: str | None = None) -> dataclasses.Field:
    """A new field with the declaration of field ``name`` of ``cls``: one parameter that two
    records share (e.g. the satellites' masses, in the plant's and the controller's parameters),
    with its own ``description`` if given (what it means to this record)."""
    declaration = _declaration(cls, name)
    metadata = dict(declaration.metadata) if description is None else {**declaration.metadata,
                                                                       "description": description}
    return dataclasses.field(default=declaration.default, default_factory=declaration.default_factory,
                             metadata=metadata)


def description_of(cls, name: str) -> str:
    """The declared description of field ``name`` of ``cls``."""
    return _declaration(cls, name).metadata["description"]


def _declaration(cls, name: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(cls) if f.name == name)


def declarations(cls) -> list[dataclasses.Field]:
    """The fields of ``cls`` declared with :func:`parameter` or :func:`group`, in declaration order."""
    return [f for f in dataclasses.fields(cls) if "description" in f.metadata]


def shape_for(declaration: dataclasses.Field, n: int) -> tuple[int, ...]:
    """The declared shape with :data:`N` replaced by ``n`` (``()`` for a scalar)."""
    return tuple(n if size == N else size for size in declaration.metadata["shape"])


def default_for(declaration: dataclasses.Field, n: int):
    """The declared default for a formation of ``n`` satellites."""
    metadata = declaration.metadata
    if metadata.get("default_for") is not None:
        return metadata["default_for"](n)
    if "group" in metadata:
        return metadata["group"]()
    if declaration.default is not dataclasses.MISSING:
        return declaration.default
    if declaration.default_factory is not dataclasses.MISSING:
        return declaration.default_factory()
    raise TypeError(f"parameter {declaration.name} declares no default")
