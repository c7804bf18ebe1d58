"""``python -m bento_control.bag.bench`` (documented): the same as ``bento bench bag``."""
import sys

from bento_control.bench.bag import main

if __name__ == "__main__":
    sys.exit(main())
