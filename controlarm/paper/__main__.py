"""``python -m controlarm.paper``: reproduce the paper's experiment and write the results."""

import sys

from ._cli import main

if __name__ == "__main__":
    sys.exit(main())
