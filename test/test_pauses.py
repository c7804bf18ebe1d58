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
