"""``python -m drillopt.cli``."""

import sys

from drillopt.cli.app import main

sys.exit(main())
