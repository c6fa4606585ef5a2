"""``python -m dobac_pin.cli``: the same as ``dobac-pin``."""

import sys

from .app import main

sys.exit(main())
