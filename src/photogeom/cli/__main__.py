"""``python -m photogeom.cli``: the same as the ``photogeom`` command."""

import sys

from photogeom.cli import main

sys.exit(main())
