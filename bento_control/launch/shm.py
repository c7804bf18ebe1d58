"""Fast DDS shared-memory files left in ``/dev/shm`` by killed nodes: find them, remove them.

ROS-free: this module only reads and removes files. Fast DDS keeps a participant's shared
memory in ``/dev/shm`` under its domain name, ``fastrtps`` in Fast DDS 2.x (2.14.5 in the Jazzy
wheels), ``fastdds`` from 3.0. A process that exits normally removes its files; one killed by
a signal leaves them. What 2.14 creates (read in eProsima/Fast-DDS, branch 2.14.x, tag v2.14.5):

* a data segment ``fastrtps_<16 hex>`` and its lock file ``fastrtps_<16 hex>_el``, which the
  owner holds with ``flock(LOCK_EX)`` while the segment lives
  (``src/cpp/rtps/transport/shared_mem/SharedMemManager.hpp``, ``RobustExclusiveLock``);
* a port ``fastrtps_port<N>``, its named mutex ``sem.fastrtps_port<N>_mutex`` (a POSIX
  semaphore) and a reader lock file: ``_el`` (``flock(LOCK_EX)``, one reader) or ``_sl``
  (``flock(LOCK_SH)``, several readers)
  (``src/cpp/rtps/transport/shared_mem/SharedMemGlobal.hpp``, ``Port::is_zombie``;
  ``src/cpp/utils/shared_memory/RobustExclusiveLock.hpp``, ``RobustSharedLock.hpp``).

The kernel drops an ``flock`` when its holder dies, however it dies. So the stale test of
``fastdds shm clean`` (``tools/fastdds/shm/clean.py``, the same file as the ``fastdds`` tool in
this venv) is: a lock file ``fastrtps_<16 hex>(_el|_sl)`` or ``fastrtps_port<N>(_el|_sl)`` on
which ``flock(LOCK_EX | LOCK_NB)`` succeeds belongs to nobody alive; it goes with its segment
(and a port with its ``sem.*_mutex``). :func:`clean` applies that test, a little stricter:

* only to files that were not in the :func:`snapshot` taken when the session started (a
  segment or port any of whose files was there before is left alone entirely), and that are
  regular files of this user;
* a port goes only when every lock file it has is free (``clean.py`` looks at each alone);
* the locks stay held while the files are removed, so that no participant takes one
  meanwhile (Fast DDS re-checks the path after locking, ``open_and_lock_file``).

Files younger than :data:`SETTLE_S` are left alone too, whatever their locks say: a
participant starting meanwhile (another session's) creates a segment's or a port's files and
only then takes their locks, and a clean that tested (and so held) such a lock in between
would take the files from under it, or make its ``flock`` fail. A group counts as young while
any of its files was modified less than :data:`SETTLE_S` ago; a node killed in a session's
last seconds leaves its files for a later clean to find stale... or for good, as before.

A port can also be left *without* a lock file: its reader closed normally and removed its
lock, but a killed writer's reference count kept the segment. That is most of what a session
with a ``kill -9`` leaves, and what piles up in ``/dev/shm``; ``fastdds shm clean`` has no test
for it and keeps it (Fast DDS reopens such a port when it needs that number again). Here such
a file (a port, a mutex, a segment without its lock) is stale when no live process maps it or
has it open (``/proc/<pid>/maps``, ``/proc/<pid>/fd``); it is kept when that cannot be read for
a live Fast DDS participant (a process holding a Fast DDS lock, ``/proc/locks``), e.g. another
user's when we are not root. (A live peer of a dead writer removes the dead one's data
segment itself within about 5 s: ``SharedMemManager::SegmentWrapper::check_alive``.)
"""
from __future__ import annotations

import fcntl
import logging
import os
import re
import stat
import time
from collections.abc import Iterable
from pathlib import Path

log = logging.getLogger(__name__)

SHM_DIR = Path("/dev/shm")
PROC_DIR = Path("/proc")
_DOMAIN = r"(?:fastrtps|fastdds)"  # Fast DDS's domain name: 2.x, 3.x
_SEGMENT = re.compile(rf"^(?P<key>{_DOMAIN}_[0-9a-z]{{16}})(?P<lock>_el|_sl)?$")
_PORT = re.compile(rf"^(?P<key>{_DOMAIN}_port\d{{1,5}})(?P<lock>_el|_sl)?$")
_MUTEX = re.compile(rf"^sem\.(?P<key>{_DOMAIN}_port\d{{1,5}})_mutex$")
LOCK_SUFFIXES = ("_el", "_sl")
#: s since its newest file's modification before a segment or port may be removed
SETTLE_S = 3.0


def key_of(name: str) -> str | None:
    """The segment or port a Fast DDS file belongs to (``fastrtps_port7411`` for
    ``sem.fastrtps_port7411_mutex``); None for a file that is not Fast DDS's."""
    m = _PORT.match(name) or _MUTEX.match(name) or _SEGMENT.match(name)
    return m["key"] if m else None


def groups(names: Iterable[str]) -> dict[str, set[str]]:
    """Fast DDS file names by the segment or port they belong to (others left out)."""
    out: dict[str, set[str]] = {}
    for name in names:
        key = key_of(name)
        if key is not None:
            out.setdefault(key, set()).add(name)
    return out


def _listing(directory: Path) -> set[str]:
    """The Fast DDS names in ``directory`` (OSError if it cannot be listed)."""
    return {n for n in os.listdir(directory) if key_of(n) is not None}


def snapshot(directory: str | os.PathLike = SHM_DIR) -> set[str] | None:
    """The Fast DDS file names in ``directory`` now: what :func:`clean` never removes. A
    missing directory has none; None if it cannot be listed (then clean removes nothing)."""
    try:
        return _listing(Path(directory))
    except FileNotFoundError:
        return set()
    except OSError as err:
        log.warning("cannot list %s (%s): Fast DDS leftovers will not be cleaned", directory, err)
        return None


def clean(before: set[str] | None, directory: str | os.PathLike = SHM_DIR,
          proc: str | os.PathLike = PROC_DIR, settle_s: float = SETTLE_S) -> list[str]:
    """Remove the stale Fast DDS files of ``directory`` that are not in ``before`` (a
    :func:`snapshot`) and have settled (none modified in the last ``settle_s`` s); returns
    the names removed, sorted. Never raises: what cannot be examined or removed is kept and
    logged."""
    removed: list[str] = []
    if before is None:
        return removed
    directory = Path(directory)
    try:
        new = {key: files for key, files in groups(_listing(directory)).items()
               if not files & before and _ours(directory, files)
               and settled(directory, files, settle_s)}
    except OSError as err:
        log.warning("cannot list %s (%s): no Fast DDS leftovers removed", directory, err)
        return removed
    try:
        lockless = {key: files for key, files in new.items()
                    if not any(f.endswith(LOCK_SUFFIXES) for f in files)}
        for key in sorted(new.keys() - lockless.keys()):
            removed += _remove_if_unlocked(directory, new[key])
        if lockless:
            in_use = open_by_live_processes(directory, proc)
            if in_use is None:
                log.info("kept %d Fast DDS files without a lock file in %s: a participant's "
                         "memory maps cannot be read", sum(map(len, lockless.values())), directory)
            else:
                for key in sorted(lockless):
                    if not lockless[key] & in_use:
                        removed += _remove(directory, lockless[key])
    except Exception:  # noqa: BLE001 - clean runs in a finally: it must not mask the cause
        log.exception("cleaning Fast DDS leftovers in %s failed after removing %d files",
                      directory, len(removed))
    return sorted(removed)


def settled(directory: str | os.PathLike, files: Iterable[str], settle_s: float = SETTLE_S) -> bool:
    """No file of ``files`` (those still there) was modified in the last ``settle_s`` s; False
    when one cannot be examined."""
    newest = 0.0
    for name in files:
        try:
            newest = max(newest, os.lstat(os.path.join(directory, name)).st_mtime)
        except FileNotFoundError:
            continue
        except OSError:
            return False
    return time.time() - newest >= settle_s


def _ours(directory: Path, files: set[str]) -> bool:
    """Every file is a regular file of this user (another user's are another program's)."""
    for name in files:
        try:
            st = os.lstat(directory / name)
        except FileNotFoundError:
            continue
        except OSError as err:
            log.debug("cannot stat %s: %s", directory / name, err)
            return False
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.geteuid():
            return False
    return True


def _remove_if_unlocked(directory: Path, files: set[str]) -> list[str]:
    """Remove a segment or port whose lock files are all free (Fast DDS's test), holding the
    locks meanwhile; nothing if one is held, has vanished or cannot be tested."""
    locks = sorted(f for f in files if f.endswith(LOCK_SUFFIXES))
    fds: list[int] = []
    try:
        for name in locks:
            path = directory / name
            try:
                fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
            except FileNotFoundError:
                return []  # its owner closed it, or a participant reset it: not ours to do
            fds.append(fd)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                if os.fstat(fd).st_ino != os.lstat(path).st_ino:
                    return []  # replaced since we opened it (Fast DDS re-checks the same way)
            except BlockingIOError:
                return []  # a live process holds it
            except OSError as err:
                log.debug("cannot test the lock %s: %s", path, err)
                return []
        # segment and mutex first, the locks last: until then a newcomer finds the locks held
        return _remove(directory, sorted(set(files) - set(locks)) + locks)
    finally:
        for fd in fds:
            os.close(fd)


def _remove(directory: Path, names: Iterable[str]) -> list[str]:
    """Unlink ``names``; the ones removed (a file already gone is fine)."""
    removed = []
    for name in names:
        try:
            os.unlink(directory / name)
        except FileNotFoundError:
            continue
        except OSError as err:
            log.warning("cannot remove the Fast DDS leftover %s: %s", directory / name, err)
            continue
        removed.append(name)
    return removed


def lock_holders(directory: str | os.PathLike = SHM_DIR,
                 proc: str | os.PathLike = PROC_DIR) -> dict[str, set[int]] | None:
    """The Fast DDS lock files of ``directory`` that live processes hold an ``flock`` on, and
    the pids holding each (``<proc>/locks``, readable by everyone); None if it cannot be read."""
    inodes: dict[str, str] = {}
    try:
        names = _listing(Path(directory))
    except OSError as err:
        log.debug("cannot list %s: %s", directory, err)
        return None
    for name in names:
        if name.endswith(LOCK_SUFFIXES):
            try:
                st = os.lstat(os.path.join(directory, name))
            except OSError:
                continue  # gone meanwhile
            inodes[f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"] = name
    holders: dict[str, set[int]] = {}
    try:
        with open(os.path.join(proc, "locks"), encoding="ascii", errors="replace") as f:
            for line in f:  # "1: FLOCK  ADVISORY  WRITE 31364 fe:00:2147048 0 EOF"
                fields = line.replace("->", " ").split()
                if len(fields) >= 6 and fields[1] == "FLOCK" and fields[5] in inodes:
                    holders.setdefault(inodes[fields[5]], set()).add(int(fields[4]))
    except (OSError, ValueError) as err:
        log.debug("cannot read %s/locks: %s", proc, err)
        return None
    return holders


def open_by_live_processes(directory: str | os.PathLike = SHM_DIR,
                           proc: str | os.PathLike = PROC_DIR) -> set[str] | None:
    """The names of ``directory``'s files that a live process maps or has open (from
    ``<proc>/<pid>/maps`` and ``<proc>/<pid>/fd``); None if that is unknown for a live Fast DDS
    participant (a process holding a Fast DDS lock in ``directory``), whose maps cannot be read.
    A process that holds none is no participant: a port is only used through one."""
    holders = lock_holders(directory, proc)
    if holders is None:
        return None
    participants = set().union(*holders.values())
    prefix = os.path.realpath(directory) + "/"
    names: set[str] = set()
    try:
        entries = [e for e in os.scandir(proc) if e.name.isdigit()]
    except OSError as err:
        log.debug("cannot list %s: %s", proc, err)
        return None
    for entry in entries:
        try:
            with open(os.path.join(entry.path, "maps"), encoding="utf-8",
                      errors="surrogateescape") as f:
                for line in f:
                    fields = line.rstrip("\n").split(None, 5)
                    if len(fields) == 6 and fields[5].startswith(prefix):
                        names.add(fields[5][len(prefix):].removesuffix(" (deleted)"))
            fd_dir = os.path.join(entry.path, "fd")
            for fd in os.listdir(fd_dir):
                try:
                    target = os.readlink(os.path.join(fd_dir, fd))
                except FileNotFoundError:
                    continue  # closed meanwhile
                if target.startswith(prefix):
                    names.add(target[len(prefix):].removesuffix(" (deleted)"))
        except (FileNotFoundError, ProcessLookupError):
            continue  # it exited
        except OSError as err:
            if int(entry.name) in participants:
                log.debug("cannot read %s, a Fast DDS participant: %s", entry.path, err)
                return None
    return names
