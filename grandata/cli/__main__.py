"""``python -m grandata.cli VERB ...``: the same as the ``grandata`` console script."""
import sys

from grandata.cli import main

sys.exit(main())
