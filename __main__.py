"""``python -m flatbeam``: the command line (flatbeam.integration.cli)."""
import sys

from flatbeam.integration.cli import main

sys.exit(main())
