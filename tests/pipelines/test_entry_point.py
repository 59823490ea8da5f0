"""nsman.pipelines.run_entry_point: the collector's thresholds while an entry point runs, frozen after it."""

import gc

from nsman.pipelines import GC_THRESHOLDS, run_entry_point


def test_the_collector_thresholds_during_the_run_and_the_freeze_after():
    before, seen = gc.get_threshold(), []
    try:
        run_entry_point(lambda: seen.append((gc.get_threshold(), gc.get_freeze_count())))
        assert [t for t, _ in seen] == [GC_THRESHOLDS]  # set before main runs
        assert gc.get_threshold() == GC_THRESHOLDS and gc.get_freeze_count() > 0  # what was left is frozen
    finally:
        gc.unfreeze()
        gc.set_threshold(*before)
