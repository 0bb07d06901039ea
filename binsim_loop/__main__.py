"""``python -m binsim_loop``: the command line."""

import sys

try:
    from binsim_loop.cli import main
except KeyboardInterrupt:  # Ctrl-C while the command line was being imported
    print("binsim-loop: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
