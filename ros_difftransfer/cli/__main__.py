"""`python -m ros_difftransfer.cli`: the `difftransfer` command."""

import sys

from ros_difftransfer.cli import main

sys.exit(main())
