"""``python -m soilbin.workflow.cli``: the `soilbin` command."""
import sys

from .main import main

sys.exit(main())
