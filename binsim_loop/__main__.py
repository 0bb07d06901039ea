"""``python -m binsim_loop``: the command line."""

import sys

from binsim_loop.cli import main

sys.exit(main())
