"""``python -m predinav`` runs the command line."""

import sys

from predinav.cli import main

sys.exit(main())
