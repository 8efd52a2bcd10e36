"""``python -m bones`` runs the command line."""

import sys

from bones.cli.app import main

sys.exit(main())
