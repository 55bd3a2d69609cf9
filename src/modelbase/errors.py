"""The project's model errors: the only exceptions an FMU reports as a user-facing ``fmi2Error``.

Anything else raised inside an FMI call is an internal error and is logged with its traceback.
Messages name the variable (``name[j,k]``, 1-based) and the satellite.
"""
from __future__ import annotations

import numpy as np

from .names import element_name


class ModelError(Exception):
    """Base of the errors that bad parameters, inputs or states cause (not defects)."""


class ModelInputError(ModelError):
    """A parameter, input or state is unusable; the message names the variable and satellite."""


def check_finite(name: str, values: np.ndarray) -> None:
    """Raise :class:`ModelInputError` naming the first non-finite element ``name[j,k]`` (1-based)."""
    if np.isfinite(values).all():
        return
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        raise ModelInputError(f"{element_name(name, bad[0] + 1)} = {float(values[tuple(bad[0])])!r} is not finite"
                              f" (satellite {bad[0][0] + 1})")
