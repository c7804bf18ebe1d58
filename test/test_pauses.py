"""Garbage-collector pauses: start-up frozen, every collection counted and timed."""
import gc

from bento_control.ros.pauses import GcPauses, freeze_startup


def test_collections_are_counted_and_timed_per_generation_and_startup_is_frozen():
    pauses = GcPauses().install()
    try:
        gc.collect(0)
        gc.collect(2)
        gc.collect(2)
    finally:
        pauses.uninstall()
    gc.collect(2)  # not counted any more
    assert pauses.count[0] >= 1 and pauses.count[2] == 2
    assert all(m >= 0 for m in pauses.max_ms) and pauses.max_ms[2] > 0
    assert "gen2 2 collections" in pauses.summary()
    try:
        freeze_startup()
        assert gc.get_freeze_count() > 1000  # this interpreter's modules and objects
    finally:
        gc.unfreeze()


def test_p50_p99_max_are_the_nearest_rank_values_in_ms():
    from bento_control.ros.pauses import p50_p99_max
    assert p50_p99_max([3_000_000, 1_000_000, 2_000_000]) == (2.0, 3.0, 3.0)
    assert p50_p99_max(range(1_000_000, 201_000_000, 1_000_000)) == (101.0, 199.0, 200.0)
