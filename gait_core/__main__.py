"""``python -m gait_core``: see :mod:`gait_core.cli`."""
import sys

from .cli import main

sys.exit(main())
