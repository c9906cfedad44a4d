"""`python -m odin_mj.cli`: the `odin-mj` command line."""

import sys

from odin_mj.cli import main

sys.exit(main())
