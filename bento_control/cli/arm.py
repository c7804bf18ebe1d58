"""``bento arm estop``: the emergency stop of a running real (or emulated) Bento Arm.

    bento arm estop [--timeout S]

Calls the driver's ``/bento/arm/estop`` service (std_srvs/Trigger): every servo's torque is
turned off at once and stays off until ``bento-arm-dxl`` restarts. Exit code 0 when the driver
confirmed it, 1 otherwise (with the reason).
"""
from __future__ import annotations

import sys

from bento_control.cli.args import OneLineParser


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="bento arm", description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=("estop",))
    ap.add_argument("--timeout", type=float, default=5.0, metavar="S",
                    help="s to wait for the driver's service (default 5)")
    args = ap.parse_args(argv)
    from bento_control.ros.arm_dxl_node import call_estop
    ok, message = call_estop(args.timeout)
    print(f"bento arm estop: {message}", file=sys.stdout if ok else sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
