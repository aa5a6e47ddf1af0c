"""``python -m phasemp``: see :mod:`phasemp.cli`."""

import sys

from phasemp.cli import main

sys.exit(main())
