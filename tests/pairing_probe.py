"""A callback that records what the two arms of one seed must share: the initial weights, the frames of
every training batch in order, and the (augmented) pixels and labels they arrive with."""

import hashlib
import json

import lightning.pytorch as pl
import torch


def _digest(*tensors: torch.Tensor) -> str:
    h = hashlib.sha256()
    for t in tensors:
        h.update(t.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


class PairingProbe(pl.Callback):
    def __init__(self, out: str) -> None:
        self.out = out
        self.seen: dict = {"init": None, "batches": []}

    def on_fit_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        state = pl_module.net.state_dict()
        self.seen["init"] = {k: _digest(v) for k, v in state.items()}

    def on_train_batch_start(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, batch, batch_idx
    ) -> None:
        x, y, index = batch
        self.seen["batches"].append([trainer.current_epoch, index.tolist(), _digest(x), _digest(y)])

    def on_fit_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        with open(self.out, "w") as f:
            json.dump(self.seen, f)
