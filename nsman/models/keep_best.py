"""Keep the best policy: a REINFORCE stage ends with the parser weights of its best val accuracy.

Shared by NS-MAN's REINFORCE (:class:`~nsman.models.lit_reinforce.LitReinforce`) and NS-VQA's
(:class:`~nsman.models.lit_nsvqa_parser.LitNSVQAReinforce`). The module has ``self.parser``, a
``val/acc`` MeanMetric ``self.acc`` and a ``keep_best`` hyper-parameter; it calls
:meth:`remember_start` with the accuracy before the first update (the start counts as a candidate).
"""

from __future__ import annotations


class KeepBestParser:
    LOG_NAME = "REINFORCE"  # how the stage names itself in the two lines it prints

    def _snapshot(self) -> dict:
        return {k: v.detach().clone() for k, v in self.parser.state_dict().items()}

    def remember_start(self, acc: float) -> None:
        self.acc_before = acc
        self._best = (acc, self._snapshot())

    def on_validation_epoch_end(self) -> None:
        acc = float(self.acc.compute())
        if getattr(self, "_best", None) is not None and acc > self._best[0]:
            self._best = (acc, self._snapshot())

    def on_fit_end(self) -> None:
        best = getattr(self, "_best", None)
        if self.hparams.keep_best and best is not None:
            self.parser.load_state_dict(best[1])
            print(f"{self.LOG_NAME}: keeping the weights of the best {self.hparams.eval_split} accuracy "
                  f"{100 * best[0]:.1f}% (before fine-tuning {100 * self.acc_before:.1f}%)")
