import sys

from emff_system.cli import main

sys.exit(main())
