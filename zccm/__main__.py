"""`python -m zccm`: the same command as `zccm`."""

import sys

from .cli import main

sys.exit(main())
