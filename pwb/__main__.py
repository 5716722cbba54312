"""``python -m pwb``: the same as the ``pwb`` console script."""

import sys

from pwb.cli import main

sys.exit(main())
