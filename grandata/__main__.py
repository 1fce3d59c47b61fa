"""``python -m grandata``: the ``grandata`` command line."""
from grandata.cli import main

raise SystemExit(main())
