"""Role contracts: what a component must have, handed to the master by the layer that knows the
roles (the master itself knows none).

Without a contract everything the SSP connects or binds at a component is required, and its inputs
may stay unconnected: they keep their start values, with a warning unless the SSP's annotation
declares them open (``openInputs``)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


def _never(base: str) -> bool:
    return False


@dataclass(frozen=True)
class Contract:
    """The contract of one component (the master's ``contracts`` map component names to them)."""

    required_inputs: tuple[str, ...] = ()        # base names of the inputs that must be connected
    optional: Callable[[str], bool] = _never     # whether a variable (base name) the FMU lacks may be skipped
    reference: str = ""                          # what messages cite, e.g. "the controller contract, docs/…"
