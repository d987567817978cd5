"""``python -m hexlin.campbell``: see :mod:`hexlin.cli.campbell`."""

import sys

from ..cli.campbell import main

if __name__ == "__main__":
    sys.exit(main())
