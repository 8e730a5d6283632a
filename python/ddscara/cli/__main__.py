"""``python -m ddscara.cli``: the same as ``python -m ddscara`` and the ``ddscara`` console script."""
from __future__ import annotations

import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
