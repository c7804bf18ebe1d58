"""``python -m bento_control.cli``: the ``bento`` command."""
import sys

from bento_control.cli.main import main

sys.exit(main())
