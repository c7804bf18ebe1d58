"""``bento bag info PATH`` and ``bento bag recover PATH`` (play comes with the recorder)."""
from __future__ import annotations

import argparse
import sys

from .errors import BagError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bento bag", description="rosbag2-compatible MCAP bags")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    info = sub.add_parser("info", help="summary like `ros2 bag info`")
    info.add_argument("path", help="bag directory or .mcap file")
    rec = sub.add_parser("recover", help="rescue a bag whose writer was killed")
    rec.add_argument("path", help="bag directory or .mcap file")
    rec.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    args = parser.parse_args(argv)
    try:
        if args.verb == "info":
            from .info import format_info
            from .reader import open_bag
            print(format_info(open_bag(args.path)))
        else:
            from .recover import recover
            bag, saved = recover(args.path, args.compression)
            print(f"{bag}: recovered {saved} messages (the damaged file is kept as *.damaged)")
    except BagError as err:
        print(f"bento bag {args.verb}: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
