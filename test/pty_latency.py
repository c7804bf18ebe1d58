"""Round trips over a pty (or a socketpair) between two SCHED_FIFO processes, as the servo-bus
emulator (priority 11) and a driver (priority 10) make them: how often one exceeds the
Dynamixel read's 3 ms margin on this machine (a measurement for docs/testing.md, not a test).

    sudo python test/pty_latency.py [N] [--socketpair]   # prints percentiles in ms

The writer writes one byte to the master side, the reader answers it from the other side,
every 10 ms. Needs the right to set SCHED_FIFO (root or CAP_SYS_NICE).
"""
import os
import pty
import socket
import sys
import time
import tty

MARGIN_MS = 3.0


def main() -> None:
    n = int(next((a for a in sys.argv[1:] if a.isdigit()), "500"))
    if "--socketpair" in sys.argv:
        a, b = socket.socketpair()
        master, slave = a.detach(), b.detach()
    else:
        master, slave = pty.openpty()
        tty.setraw(slave)
    pid = os.fork()
    if pid == 0:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        os.close(master)
        for _ in range(n):
            os.write(slave, os.read(slave, 1))
        os._exit(0)
    os.close(slave)
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(11))
    trips = []
    for _ in range(n):
        t = time.perf_counter()
        os.write(master, b"x")
        os.read(master, 1)
        trips.append((time.perf_counter() - t) * 1e3)
        time.sleep(0.01)
    os.waitpid(pid, 0)
    trips.sort()
    q = lambda p: trips[min(n - 1, int(p * n))]  # noqa: E731
    print(f"load {os.getloadavg()[0]:.1f}: round trip ms p50 {q(0.5):.3f} p99 {q(0.99):.3f} "
          f"max {trips[-1]:.3f}; over {MARGIN_MS:g} ms: {sum(t > MARGIN_MS for t in trips)} of {n}")


if __name__ == "__main__":
    main()
