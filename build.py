#!/usr/bin/env python3
"""Build the project's FMUs into fmus/, complete their model descriptions and validate them.

Examples:
    python build.py                          # all FMUs for the paper's five satellites
    python build.py --satellites 3 --rw-count 1 --dest /tmp/fmus
    python build.py --only OrbitPlant
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "src"
sys.path.insert(0, str(SRC))


@dataclass(frozen=True)
class Component:
    """One FMU: its pythonfmu script and the project packages it ships in resources/."""

    name: str
    script: str
    packages: tuple[str, ...]


COMPONENTS = (
    Component("OrbitPlant", "orbit_plant/orbit_plant_fmu.py", ("orbit_plant", "fmi_adapter")),
)


def build_component(component: Component, dest: Path, config: dict) -> Path:
    """Build one FMU with pythonfmu; the completed model description comes from the slave."""
    from fmi_adapter.build_config import FILE_NAME
    from pythonfmu import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="emff_build_") as tmp:
        config_file = Path(tmp) / FILE_NAME
        config_file.write_text(json.dumps(config, indent=2))
        files = [SRC / package for package in component.packages] + [config_file]
        return FmuBuilder.build_FMU(SRC / component.script, dest=dest, project_files=files,
                                    canGetAndSetFMUstate=True, canSerializeFMUstate=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--satellites", type=int, default=5, help="number of satellites n (default 5)")
    parser.add_argument("--rw-count", type=int, default=None,
                        help="default number of wheel-carrying satellites 1..n (default n); "
                             "a parameter of the FMUs, so it can also be changed at run time")
    parser.add_argument("--dest", type=Path, default=ROOT / "fmus", help="output folder (default fmus/)")
    parser.add_argument("--only", action="append", choices=[c.name for c in COMPONENTS],
                        help="build only this FMU (repeatable)")
    args = parser.parse_args(argv)
    n = args.satellites
    rw_count = n if args.rw_count is None else args.rw_count
    if n < 2:
        parser.error(f"--satellites must be at least 2, got {n}")
    if not 1 <= rw_count <= n:
        parser.error(f"--rw-count must lie in 1..{n}, got {rw_count}")
    config = {"satellites": n, "rw_count": rw_count}

    from fmpy.validation import validate_fmu

    args.dest.mkdir(parents=True, exist_ok=True)
    failed = False
    for component in COMPONENTS:
        if args.only and component.name not in args.only:
            continue
        fmu = build_component(component, args.dest, config)
        problems = validate_fmu(str(fmu))
        status = "ok" if not problems else f"{len(problems)} problem(s)"
        print(f"{fmu}: {status}")
        for problem in problems:
            print(f"  {problem}")
        failed |= bool(problems)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
