"""``python -m bento_learning.bench`` (documented): the same as ``bento bench``."""
import sys

from bento_learning.tools.bench import main

if __name__ == "__main__":
    sys.exit(main())
