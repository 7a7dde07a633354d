"""``python -m visrhc``: the same as the ``visrhc`` console script."""

import sys

from visrhc.cli import main

sys.exit(main())
