"""The base LightningModule of every stage: it writes self-describing checkpoints.

A module that subclasses :class:`NSManModule` stores the resolved run config inside every
checkpoint (under :data:`nsman.checkpoint.CONFIG_KEY`), so :func:`nsman.checkpoint.load_module`
rebuilds it with no other file.
"""

from __future__ import annotations

from typing import Any

import lightning.pytorch as pl

from nsman.checkpoint import CONFIG_KEY


class NSManModule(pl.LightningModule):
    run_config: dict[str, Any] | None = None

    def attach_run_config(self, cfg: dict[str, Any]) -> None:
        self.run_config = cfg

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        if self.run_config is not None:
            checkpoint[CONFIG_KEY] = self.run_config
