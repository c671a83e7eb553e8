"""``python -m ccrobot.cli ...`` runs the command-line interface (the same as ``ccrobot ...``)."""

import sys

from ccrobot.cli import entry

sys.exit(entry())
