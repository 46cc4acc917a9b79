"""``python -m sreinforce``: the command line."""

import sys

from sreinforce.cli import main

sys.exit(main())
