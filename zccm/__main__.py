"""`python -m zccm`: the same command as `zccm`."""

import sys

from zccm.cli.main import main

sys.exit(main())
