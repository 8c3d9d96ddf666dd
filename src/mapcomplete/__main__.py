"""``python -m mapcomplete`` is the ``mapcomplete`` command."""

import sys

from mapcomplete.cli.main import main

sys.exit(main())
