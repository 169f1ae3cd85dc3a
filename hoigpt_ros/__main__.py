"""``python -m hoigpt_ros`` runs the ``hoigpt`` CLI."""

import sys

from .cli import main

sys.exit(main())
