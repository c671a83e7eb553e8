"""``python -m ccrobot ...`` runs the command-line interface (the same as ``ccrobot ...``)."""

import sys

from ccrobot.cli import entry

sys.exit(entry())
