"""``python -m hill_mj`` runs the ``hill-mj`` command line."""

import sys

try:
    from hill_mj.cli import main
except KeyboardInterrupt:  # Ctrl-C while starting: one line, as main() does
    sys.stderr.write("hill-mj: interrupted\n")
    sys.exit(130)

sys.exit(main())
