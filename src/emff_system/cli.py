"""Command line: run an SSP scenario with the Gauss-Seidel master, reproduce the paper's results, or
check whether an FMU can run on this machine (docs/command-line.md).

Every run writes a new folder, results/<system>_<scenario>[_variant]_<YYYYmmdd-HHMMSS>/, with the
recording (CSV), its plot (PNG) and summary.json, and results/latest points to it. The CSV is written
as the run goes; a run that fails, or that Ctrl-C or SIGTERM stops (between two steps), keeps its rows
and its summary.json says the result is incomplete.

Examples:
    python -m emff_system run ssp/EmffProposed.ssp --scenario maintenance --orbits 2
    python -m emff_system run ssp/EmffConventional.ssp --stop-time 600 --em-model 1
    python -m emff_system run --stop-time 20 --set allocator.mu_max=1e3 -o try1
    python -m emff_system paper --orbits-scale 1.0
    python -m emff_system campaign --scenario reconfiguration --samples 64 --position-spread 0.01
    python -m emff_system doctor fmus/OrbitPlant.fmu
    python -m emff_system complete MyController.fmu
    python -m emff_system swap ssp/EmffProposed.ssp controller=MyController.fmu -o Mine.ssp
"""
from __future__ import annotations

import argparse
import sys

from .campaign import command as campaign
from .commands import paper, run, tools
from .report import EXIT_STATUS
from .signals import EXIT_INTERRUPTED, Terminated, unwinding


def build_parser() -> argparse.ArgumentParser:
    """The command line: each subcommand's parser is made next to its command."""
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(prog="python -m emff_system", description=__doc__, epilog=EXIT_STATUS,
                                     formatter_class=formatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="{run,paper,campaign,doctor,complete,swap}")
    run.add_parser(sub, formatter)
    paper.add_parser(sub, formatter)
    campaign.add_parser(sub, formatter)
    tools.add_parsers(sub)
    return parser


def main(argv=None) -> int:
    """Parse ``argv``, run the command; its exit status. Every error a user sees ends here: a class
    with an ``exit_status`` prints ``error: <text>`` and returns it (any other exception is a bug,
    raised with its traceback), a signal outside a run its own line and status."""
    args = build_parser().parse_args(argv)
    unwinding()
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated as exc:
        print(exc, file=sys.stderr)
        return exc.exit_status
    except Exception as exc:
        status = getattr(exc, "exit_status", None)
        if status is None:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return status


if __name__ == "__main__":
    sys.exit(main())
