"""`python -m cobra_drake.cli`: the command line."""

import sys

from cobra_drake.cli.main import main

sys.exit(main())
