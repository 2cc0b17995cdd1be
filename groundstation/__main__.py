"""`python -m groundstation`: the `groundstation` command line."""

import sys

from groundstation.cli import main

sys.exit(main())
