"""``python -m meshseg``: the same as the ``meshseg`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
