"""``python -m backend.cli``. Guarded, because a spawned controller process re-imports it."""

import sys

from backend.cli import main

if __name__ == "__main__":
    sys.exit(main())
