"""``python -m cosim.cli``: the ``cosim`` command (``cosim run --isolate`` starts its child so)."""

import sys

from cosim.cli import main

sys.exit(main())
