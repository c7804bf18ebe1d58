"""Process memory, from /proc (ROS-free): for the launcher's and the engine's summaries."""
from __future__ import annotations

from pathlib import Path


def _proc_kb(path: str, key: str) -> float:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key):
                return int(line.split()[1]) / 1024
    except (OSError, IndexError, ValueError):
        pass
    return 0.0


def rss_mb(pid: int) -> float:
    """Resident memory of a process in MB, from /proc (0 if it is gone); pages it shares
    with other processes (libraries) are counted in full."""
    return _proc_kb(f"/proc/{pid}/status", "VmRSS:")


def pss_mb(pid: int) -> float:
    """Proportional resident memory of a process in MB (0 if it is gone): a page shared by
    n processes counts 1/n, so summed over a set of processes it is their resident memory
    with every page counted once."""
    return _proc_kb(f"/proc/{pid}/smaps_rollup", "Pss:")
