"""Task functions behind the entry points: train (one curriculum stage), evaluate."""

from __future__ import annotations

import gc
from collections.abc import Callable

GC_THRESHOLDS = (100_000, 10, 10)  # Python's default: (700, 10, 10)


def run_entry_point(main: Callable[[], object]) -> None:
    """Run ``train.py`` / ``eval.py``'s Hydra ``main`` with the cyclic garbage collector's youngest generation
    collected every 100,000 allocations instead of 700, then freeze what is left so that the pass at interpreter
    exit skips it (the OS reclaims that memory).

    Why (measured on mini, docs/RESULTS.md "the garbage collector's thresholds"): a run makes next to no cyclic
    garbage (all of ``eval.py data=mini split=val`` frees 52k objects through the collector), while its full passes
    walk every live object: the loaded models, feature caches, question records, tags and parses (0.74M objects
    for ``stage=reinforce``, 0.9M at the end of the val evaluation). At the default thresholds they cost the val
    evaluation ~4 s and its exit pass ~2 s more, and REINFORCE ~2.7 s while it loads plus ~0.7 s at exit. Results
    are unchanged (bit-identical weights and metrics, identical evaluation outputs); peak memory is ~0.1 GB higher
    on mini val."""
    gc.set_threshold(*GC_THRESHOLDS)
    main()
    gc.freeze()
