"""``python -m sitl``: run the mock vehicle until SIGINT/SIGTERM."""

import sys

from sitl.cli import main

sys.exit(main())
