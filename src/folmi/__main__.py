"""``python -m folmi``: the command line; an interrupt at any point is one line, exit 130."""

import sys

from ._entry import main

sys.exit(main())
