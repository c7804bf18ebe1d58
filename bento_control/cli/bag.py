"""``bento bag info|play|recover PATH``: inspect, replay and rescue bags."""
from __future__ import annotations

import sys

from bento_control.bag.errors import BagError
from bento_control.cli.args import OneLineParser


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="bento bag", description="rosbag2-compatible MCAP bags")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    info = sub.add_parser("info", help="summary like `ros2 bag info`")
    info.add_argument("path", help="bag directory or .mcap file")
    rec = sub.add_parser("recover", help="rescue a bag whose writer was killed")
    rec.add_argument("path", help="bag directory or .mcap file")
    rec.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    play = sub.add_parser("play", help="republish with the recorded timing and QoS (and /clock "
                          "when the bag was on sim time)")
    play.add_argument("path", help="bag directory or .mcap file")
    play.add_argument("--rate", "-r", type=float, default=1.0, help="speed factor (default 1)")
    play.add_argument("--topics", nargs="+", metavar="TOPIC",
                      help="play only these topics (default: all but /bento/arm/velocity_command, "
                           "which would drive a live arm; name it to play it)")
    play.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                      help="skip the first S seconds of the bag")
    play.add_argument("--loop", "-l", action="store_true", help="play again and again (Ctrl-C "
                                                                "stops)")
    play.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                      help="wait up to S s for every topic to have a subscriber before playing")
    clock = play.add_mutually_exclusive_group()
    clock.add_argument("--clock", dest="clock", action="store_true", default=None,
                       help="publish /clock from the log times (default: if recorded on sim time)")
    clock.add_argument("--no-clock", dest="clock", action="store_false")
    args = parser.parse_args(argv)
    try:
        if args.verb == "info":
            from bento_control.bag.info import format_info
            from bento_control.bag.reader import open_bag
            print(format_info(open_bag(args.path)))
        elif args.verb == "play":
            from bento_control.bag.reader import open_bag
            from bento_control.bag.ros.play_node import play
            n = play(open_bag(args.path), args.topics, args.rate, args.start_offset, args.loop,
                     args.wait_for_subscribers, args.clock)
            print(f"{args.path}: published {n} messages")
        else:
            from bento_control.bag.recover import recover
            bag, saved = recover(args.path, args.compression)
            print(f"{bag}: recovered {saved} messages (a damaged file is kept as *.damaged)")
    except BagError as err:
        print(f"bento bag {args.verb}: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
