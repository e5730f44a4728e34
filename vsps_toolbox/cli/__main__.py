"""``python -m vsps_toolbox.cli``."""

import sys

from . import main

sys.exit(main())
