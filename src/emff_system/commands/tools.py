"""``python -m emff_system doctor``, ``complete`` and ``swap``: an FMU's runtime check, completing a
user's FMU's model description, and an SSP with other FMUs in some components."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..arguments import REPLACE_HELP, replacement
from ..complete import complete_fmu
from ..swap import swap_ssp


def add_parsers(sub) -> None:
    """The ``doctor``, ``complete`` and ``swap`` subcommands."""
    doctor = sub.add_parser("doctor", help="say whether an FMU can run on this machine: each Python it would "
                                           "try, in order, and what to install if none fits (docs/runtime.md)",
                            description="Say whether an FMU can run on this machine.")
    doctor.add_argument("fmu", type=Path, help="an FMU built by build.py")
    doctor.set_defaults(handler=cmd_doctor)

    complete = sub.add_parser("complete", help="add units, explicit variabilities and the ModelStructure to an "
                                               "FMU (e.g. made with pythonfmu) so that it passes fmpy validate",
                              description="Complete a user's FMU's model description so that it passes fmpy validate.")
    complete.add_argument("fmu", type=Path, help="the FMU to complete (rewritten in place without -o)")
    complete.add_argument("-o", "--output", type=Path, metavar="FMU", help="write the completed FMU here instead")
    complete.set_defaults(handler=cmd_complete)

    swap = sub.add_parser("swap", help="write an SSP with other FMUs in some components, checked against "
                                       "the controller contract (docs/ControllerContract.md)",
                          description="Write a copy of an SSP with other FMUs in some of its components.")
    swap.add_argument("ssp", type=Path, help="the SSP to start from, e.g. ssp/EmffProposed.ssp")
    swap.add_argument("replacements", type=replacement, nargs="+", metavar="COMPONENT=FMU", help=REPLACE_HELP)
    swap.add_argument("-o", "--output", type=Path, required=True, metavar="SSP", help="the SSP to write")
    swap.set_defaults(handler=cmd_swap)


def cmd_doctor(args: argparse.Namespace) -> int:
    from fmi_adapter.runtime import doctor

    return doctor(str(args.fmu))


def cmd_complete(args: argparse.Namespace) -> int:
    complete_fmu(args.fmu, args.output)
    return 0


def cmd_swap(args: argparse.Namespace) -> int:
    swap_ssp(args.ssp, dict(args.replacements), args.output)
    print(f"wrote {args.output}")
    return 0
