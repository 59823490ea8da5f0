"""Training wall time inside a checkpoint: the baselines' modules record how long their fit took.

``FitTimer`` (a mixin before :class:`~nsman.models.base.NSManModule`) starts a clock when training
starts and writes ``checkpoint["fit_seconds"]`` (the wall time from the first training batch's setup to
the save, validation included), so a table can name each model's training time without a log.
"""

from __future__ import annotations

import time
from typing import Any

FIT_SECONDS = "fit_seconds"


class FitTimer:
    _fit_t0: float | None = None

    def on_train_start(self) -> None:
        if self._fit_t0 is None:
            self._fit_t0 = time.perf_counter()
        super().on_train_start()  # type: ignore[misc]

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        super().on_save_checkpoint(checkpoint)  # type: ignore[misc]
        if self._fit_t0 is not None:
            checkpoint[FIT_SECONDS] = time.perf_counter() - self._fit_t0


def fit_seconds(path) -> float | None:
    """The training wall time a checkpoint recorded (None: not recorded)."""
    from nsman.checkpoint import read_checkpoint

    return read_checkpoint(path).get(FIT_SECONDS)
