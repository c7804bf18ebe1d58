"""An argparse parser whose usage errors are one line (``prog: error: ...``), exit code 2."""
from __future__ import annotations

import argparse
import sys


class OneLineParser(argparse.ArgumentParser):
    """Like :class:`argparse.ArgumentParser`, but a bad argument prints one line, not usage."""

    def error(self, message: str):
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)
