"""Command-line arguments shared by the commands: argparse ``type=`` functions, help texts, the
output options of ``run`` and ``paper``, and the project's SSP folder."""
from __future__ import annotations

import argparse
import math
import os
import re
from pathlib import Path

from .errors import UsageError
from .results_folder import shown

ROOT = Path(__file__).resolve().parents[2]   # the project (its ssp/ holds the built systems)

STEP_MEAN_HELP = ("feed the controller the plant's state averaged over each step instead of its end value "
                  "(the plant's step_mean_outputs)")
STEP_HELP = ("communication step in s, or 'ac' for one AC period 2*pi/omega_f (default: 0.1 s in the averaged "
             "model, one AC period in the instantaneous model)")
EM_MODEL_HELP = ("electromagnetic model of the plant: 0 averaged over the AC cycle (default), 1 instantaneous, "
                 "2 instantaneous near-field (finite coils of radius plant.coil_radius, set with --set)")
OUTPUT_INTERVAL_HELP = "simulated time between recorded samples in the CSV, in s (default: %(default)g)"
REPLACE_HELP = ("COMPONENT=FMU: the SSP's component (controller, plant, allocator, unloader) runs FMU instead, "
                "checked against its contract (docs/ControllerContract.md)")


def positive(text: str) -> float:
    """A finite positive number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text} must be finite and positive")
    return value


def step_argument(text: str):
    """A step in s, or "ac"."""
    if text == "ac":
        return text
    try:
        float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a step in s nor 'ac'") from None
    return positive(text)


def setting_argument(text: str) -> tuple[str, str, str]:
    """``COMPONENT.PARAMETER=VALUE``."""
    match = re.fullmatch(r"(\w+)\.([\w\[\],]+)=(.+)", text)
    if not match:
        raise argparse.ArgumentTypeError(f"{text!r} is not COMPONENT.PARAMETER=VALUE (e.g. allocator.mu_max=1e3)")
    return match[1], match[2], match[3]


def variable_argument(text: str) -> str:
    """``COMPONENT.VARIABLE``."""
    if not re.fullmatch(r"\w+\.[\w\[\],]+", text):
        raise argparse.ArgumentTypeError(f"{text!r} is not COMPONENT.VARIABLE (e.g. controller.tau_cmd)")
    return text


def replacement(text: str) -> tuple[str, Path]:
    """``COMPONENT=FMU`` → (component, FMU path)."""
    component, sep, fmu = text.partition("=")
    if not (sep and component and fmu):
        raise argparse.ArgumentTypeError(f"{text!r} is not COMPONENT=FMU (e.g. controller=MyController.fmu)")
    return component, Path(fmu)


def add_output_options(parser: argparse.ArgumentParser, what: str) -> None:
    """``--results``, ``-o/--output``, ``--force`` (:mod:`emff_system.results_folder`) and ``--quiet``."""
    parser.add_argument("--results", type=Path, default=Path("results"), metavar="DIR",
                        help=f"folder in which {what} makes a new folder named after it and the time it started; "
                             f"DIR/latest points to the newest (default: results/ in the working folder)")
    parser.add_argument("-o", "--output", type=Path, metavar="DIR",
                        help="write into DIR itself instead; refused if DIR already holds files this would write, "
                             "unless --force")
    parser.add_argument("--force", action="store_true",
                        help="with --output: remove the files an older result left there before the run")
    parser.add_argument("--quiet", action="store_true", help="print no progress on stderr (FMU warnings and errors still)")


def existing_ssp(path: Path) -> Path:
    """``path``, an SSP file; else a :class:`UsageError` listing the project's SSPs."""
    if path.is_file():
        return path
    folder = ROOT / "ssp"
    found = sorted(p.name for p in folder.glob("*.ssp"))
    listing = (f"the SSPs in {shown(folder)}{os.sep}: {', '.join(found)}" if found else
               f"{shown(folder)}{os.sep} holds no SSP yet: run `python build.py`")
    raise UsageError(f"{shown(path)}: no such SSP file; {listing}")
