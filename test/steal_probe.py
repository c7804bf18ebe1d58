"""How long a SCHED_FIFO process (priority 11, as the servo-bus emulator) goes without the CPU
on this machine, and whether the host took the vCPU then: every gap over 50 ms between two
5-ms sleeps, with each CPU's steal time (``/proc/stat``, ticks of 10 ms) during that gap
(a measurement for docs/testing.md, not a test).

    sudo python test/steal_probe.py [SECONDS]   # default 20

Needs the right to set SCHED_FIFO (root or CAP_SYS_NICE).
"""
import os
import sys
import time

GAP_S = 0.05


def steal() -> dict[str, int]:
    """Each CPU's steal time so far (ticks), from /proc/stat."""
    out = {}
    with open("/proc/stat") as f:
        for line in f:
            if line.startswith("cpu") and line[3].isdigit():
                fields = line.split()
                out[fields[0]] = int(fields[8])
    return out


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(11))
    end = time.monotonic() + seconds
    last, before, gaps, n = time.monotonic(), steal(), [], 0
    total0 = sum(before.values())
    while time.monotonic() < end:
        time.sleep(0.005)
        now, after = time.monotonic(), steal()
        n += 1
        if now - last > GAP_S:
            gaps.append((now - last, {k: after[k] - before[k] for k in after}))
        last, before = now, after
    stolen = (sum(before.values()) - total0) / 100.0
    print(f"{n} sleeps in {seconds:g} s; {stolen:.2f} CPU s stolen by the host; "
          f"{len(gaps)} gaps over {GAP_S * 1e3:.0f} ms:")
    for gap, ticks in gaps:
        print(f"  {gap * 1e3:6.1f} ms  steal ticks (10 ms) per CPU: {ticks}")


if __name__ == "__main__":
    main()
