"""``python -m controlarm.tune``: requirement-based gain tuning from the command line."""

import sys

from ._cli import main

if __name__ == "__main__":
    sys.exit(main())
