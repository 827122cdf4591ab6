"""``python -m fel``: the same as the ``fel`` command."""

import sys

from fel.cli import main

sys.exit(main())
