"""``python -m hill_mj`` runs the ``hill-mj`` command line."""

import sys

from hill_mj.cli import main

sys.exit(main())
