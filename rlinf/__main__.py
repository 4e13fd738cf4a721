"""``python -m rlinf``: the command line."""

from rlinf.cli import main

raise SystemExit(main())
