"""Build-time configuration shipped inside each FMU (``resources/emff_build.json``).

``build.py`` writes it; a slave reads it from its resources folder both when pythonfmu builds the
model description and when a host instantiates the FMU, so the variable set (n satellites) and
the default wheel count (``rw_count``; without it the declared default, all satellites) are fixed
when the FMU is built.
"""
from __future__ import annotations

import json
from pathlib import Path

FILE_NAME = "emff_build.json"
DEFAULTS = {"satellites": 5}


def read_build_config(resources: str | None) -> dict:
    """The build configuration, or the defaults (the paper's five satellites)."""
    config = dict(DEFAULTS)
    if resources:
        path = Path(resources) / FILE_NAME
        if path.is_file():
            config.update(json.loads(path.read_text()))
    return config
