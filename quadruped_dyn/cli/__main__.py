"""``python -m quadruped_dyn.cli``: the same as the ``quadruped-dyn`` console script."""

import sys

from quadruped_dyn.cli.main import main

sys.exit(main())
