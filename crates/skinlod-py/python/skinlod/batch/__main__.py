"""`python -m skinlod.batch SRC -o OUT ...`: see `skinlod.batch.main`."""
import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
