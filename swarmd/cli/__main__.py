"""``python -m swarmd.cli``: the ``swarmd`` command."""

import sys

from swarmd.cli.main import main

sys.exit(main())
