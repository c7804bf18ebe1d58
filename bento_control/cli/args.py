"""Command-line helpers: an argparse parser whose usage errors are one line (``prog: error:
...``, exit code 2), and printing a result as one JSON line or ``key: value`` lines."""
from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Mapping


def keep_stdout_for_results() -> None:
    """Only our results on stdout: file descriptor 1 is pointed at stderr and ``sys.stdout``
    at a copy of the real stdout, so that what a C library prints (Fast DDS logs its errors
    on stdout, in colour) cannot corrupt a ``--json`` line; child processes inherit stderr
    as their stdout. Does nothing when stdout is closed."""
    try:
        real = os.dup(1)
    except OSError:
        return
    sys.stdout.flush()
    os.dup2(2, 1)
    sys.stdout = os.fdopen(real, "w", encoding=sys.stdout.encoding, errors=sys.stdout.errors,
                           buffering=1)  # a line at a time, for `bento topic echo | ...`


class OneLineParser(argparse.ArgumentParser):
    """Like :class:`argparse.ArgumentParser`, but a bad argument prints one line, not usage."""

    def error(self, message: str):
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def print_result(out: Mapping, as_json: bool) -> None:
    """``out`` as one JSON line (``--json``) or as ``key: value`` lines."""
    print(json.dumps(out) if as_json else "\n".join(f"{k}: {v}" for k, v in out.items()))
