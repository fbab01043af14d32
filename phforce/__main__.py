"""``python -m phforce``: the ``phforce`` command line."""

import sys

from phforce.apps.cli import main

if __name__ == "__main__":
    sys.exit(main())
