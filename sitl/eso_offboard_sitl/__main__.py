"""``python -m eso_offboard_sitl``: run the mock vehicle until SIGINT/SIGTERM."""

import sys

from .cli import main

sys.exit(main())
