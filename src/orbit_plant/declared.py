"""Parameter declarations: a parameter's default, unit and description in one place.

The core's parameter dataclasses declare their fields with :func:`parameter`; the FMU adapters
register their FMI variables from these declarations and the docs quote them, so a default or a
unit has exactly one home. Units use the FMI spelling of ``fmi_adapter.variables.UNITS``
(``"N.m.s"``, ``"A.m2"``; ``"1"`` dimensionless, ``None`` for integers and booleans).
"""
from __future__ import annotations

import dataclasses


def parameter(default=dataclasses.MISSING, unit: str | None = "1", description: str = "", *,
              default_factory=dataclasses.MISSING, **metadata) -> dataclasses.Field:
    """A dataclass field carrying ``unit`` and ``description`` (and any further ``metadata``)."""
    return dataclasses.field(default=default, default_factory=default_factory,
                             metadata={"unit": unit, "description": description, **metadata})


def declarations(cls) -> list[dataclasses.Field]:
    """The fields of ``cls`` declared with :func:`parameter`, in declaration order."""
    return [f for f in dataclasses.fields(cls) if "description" in f.metadata]
