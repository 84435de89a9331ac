"""Run the lowthrust_core command line: `python -m lowthrust_core solve FILE.yaml`."""

import sys

from .cli import main

sys.exit(main())
