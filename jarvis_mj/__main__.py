"""``python -m jarvis_mj`` is the ``jarvis-mj`` command."""

import sys

from jarvis_mj.cli import main

sys.exit(main())
