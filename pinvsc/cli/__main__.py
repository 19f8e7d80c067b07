"""``python -m pinvsc.cli``: the ``pinvsc`` command."""

import sys

from pinvsc.cli.parser import main

sys.exit(main())
