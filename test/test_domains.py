"""ROS domain ids claimed with lock files: concurrent processes never share one."""
import subprocess
import sys

import pytest

from bento_control.launch import domains

HOLD = """
import sys
from bento_control.launch import domains
c = domains.claim(sys.argv[1], range(5, 8))
print(c.domain_id, flush=True)
sys.stdin.read()  # held until the parent closes our stdin
"""


def hold(lock_dir) -> tuple[subprocess.Popen, int]:
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(lock_dir)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    return p, int(p.stdout.readline())


def test_concurrent_processes_get_distinct_ids_and_a_dead_holder_frees_its_id(tmp_path):
    procs = [hold(tmp_path) for _ in range(3)]
    try:
        assert sorted(d for _, d in procs) == [5, 6, 7]
        with pytest.raises(domains.DomainsExhausted, match="all 3 ROS domain ids are held"):
            domains.claim(tmp_path, range(5, 8))
        procs[1][0].kill()  # however it ends, the kernel drops its lock
        procs[1][0].wait()
        with domains.claim(tmp_path, range(5, 8)) as claim:
            assert claim.domain_id == procs[1][1]
    finally:
        for p, _ in procs:
            p.stdin.close()
            p.wait()


def test_a_released_claim_can_be_claimed_again_and_0_is_never_handed_out(tmp_path):
    first = domains.claim(tmp_path, range(3, 4))
    with pytest.raises(domains.DomainsExhausted):
        domains.claim(tmp_path, range(3, 4))
    first.release()
    with domains.claim(tmp_path, range(3, 4)) as again:
        assert again.domain_id == 3
    assert 0 not in domains.CLAIMABLE and set(domains.CLAIMABLE) <= set(range(233))
