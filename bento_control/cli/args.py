"""Command-line helpers: an argparse parser whose usage errors are one line (``prog: error:
...``, exit code 2), and printing a result as one JSON line or ``key: value`` lines."""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping


class OneLineParser(argparse.ArgumentParser):
    """Like :class:`argparse.ArgumentParser`, but a bad argument prints one line, not usage."""

    def error(self, message: str):
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def print_result(out: Mapping, as_json: bool) -> None:
    """``out`` as one JSON line (``--json``) or as ``key: value`` lines."""
    print(json.dumps(out) if as_json else "\n".join(f"{k}: {v}" for k, v in out.items()))
