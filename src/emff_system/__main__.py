import sys

try:
    from emff_system.cli import main
except KeyboardInterrupt:   # Ctrl-C while the modules load: nothing has started
    print("\ninterrupted", file=sys.stderr)
    sys.exit(130)   # signals.EXIT_INTERRUPTED, whose module may not be loaded yet

sys.exit(main())
