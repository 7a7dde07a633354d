"""``python -m visrhc.cli``: the same as the ``visrhc`` console script."""

import sys

from visrhc.cli import entry

sys.exit(entry())
