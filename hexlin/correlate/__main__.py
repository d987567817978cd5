"""``python -m hexlin.correlate``: see :mod:`hexlin.cli.correlate`."""

import sys

from ..cli.correlate import main

if __name__ == "__main__":
    sys.exit(main())
