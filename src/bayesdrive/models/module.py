"""LightningModule: training of the steering net by its method's loss, MC evaluation over whole splits."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch
from torch import nn
from torchmetrics import MeanMetric

from bayesdrive.config import MCConfig, upgrade_run_config
from bayesdrive.mc.dropout import stochastic_layers
from bayesdrive.mc.sampling import SamplerConfig, forget_weights
from bayesdrive.methods import MCDropout, Method
from bayesdrive.metrics import baseline_rmse, split_curves
from bayesdrive.metrics.collector import PredictionGatherer
from bayesdrive.metrics.recalibration import KINDS, Recalibration, fit_recalibration
from bayesdrive.models.predictor import Predictor
from bayesdrive.novelty import NoveltyScorer
from bayesdrive.seeding import derived_seed

Batch = tuple[torch.Tensor, torch.Tensor, torch.Tensor]


CALIBRATION_KEYS = ("target", "mean", "var", "time_s")  # per validation frame, plus its drive's name


def calibration_state(calibration: dict[str, Any]) -> dict[str, Any]:
    """`calibration_frames` as a checkpoint holds them (tensors and strings: `weights_only` loads them)."""
    out: dict[str, Any] = {
        k: torch.as_tensor(np.asarray(calibration[k], dtype=np.float64)) for k in CALIBRATION_KEYS
    }
    return out | {"drive": [str(d) for d in calibration["drive"]]}


def calibration_arrays(state: dict[str, Any]) -> dict[str, np.ndarray]:
    return {k: state[k].double().numpy() for k in CALIBRATION_KEYS} | {"drive": np.asarray(state["drive"])}


class SteeringModule(pl.LightningModule):
    """Trains on its `method`'s loss (MC dropout: MSE of curvature); every validation and test pass is an
    MC pass of its `predictor`. The method sizes the network's head (`method.adapt`).

    Validation inside `fit` uses `mc.val_samples` passes (it only feeds the loss curve and
    checkpointing); `validate` and `test` use `mc.samples`. Random streams are re-seeded
    from (seed, stage, epoch, rank) at the start of every epoch, so a resumed run repeats the masks of
    an uninterrupted one. `dropout_warmup_steps` and `channels_last` have no default here: the config
    (`dropout.warmup_steps`, `model.channels_last`) is their one home.
    """

    def __init__(
        self,
        net: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., Any] | None = None,
        mc: MCConfig | dict[str, Any] | None = None,
        seed: int = 0,
        *,
        dropout_warmup_steps: int,
        channels_last: bool,
        method: Method | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters(logger=False, ignore=["net", "optimizer", "scheduler", "method"])
        self.method = method or MCDropout()
        self.net = self.method.adapt(net)
        self.optimizer_factory, self.scheduler_factory = optimizer, scheduler
        self.mc = mc if isinstance(mc, MCConfig) else MCConfig(**(mc or {}))
        self.seed = seed
        self.dropout_warmup_steps = int(dropout_warmup_steps)
        self.channels_last = bool(channels_last)
        self.recalibration = Recalibration(tau_inv=self.mc.tau_inv)
        self.recalibrations: dict[str, Recalibration] = {}  # every kind, fitted on the final validation
        # the final validation's predictions (checkpoints.calibration_frames): conformal intervals' pool
        self.calibration: dict[str, np.ndarray] | None = None
        self.novelty: NoveltyScorer | None = None  # fitted after training on the training frames' features
        self.train_loss = MeanMetric()
        self.gatherers = nn.ModuleDict({s: PredictionGatherer(self.method.parts) for s in ("val", "test")})
        self.register_buffer("train_label_mean", torch.zeros((), dtype=torch.float64))
        # The net regresses curvature / label_scale (the training labels' RMS): curvatures are ~0.01 1/m,
        # and unscaled their MSE gradients are too small for SGD to move the net.
        self.register_buffer("label_scale", torch.ones(()))
        self.history: dict[str, list[float]] = {"train_loss": [], "val_loss": []}
        self.results: dict[str, dict[str, Any]] = {}
        self.diverged = False
        self.diverged_epoch: int | None = None  # 1-based epoch whose loss turned non-finite
        self.run_config: dict[str, Any] | None = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """One stochastic or deterministic pass (by train/eval mode): the method's point prediction in 1/m."""
        return self.method.point(self.net(x)) * self.label_scale

    def set_label_statistics(self, mean: float, rms: float) -> None:
        self.train_label_mean.fill_(mean)
        self.label_scale.fill_(rms if rms > 0 else 1.0)

    # ---- sampling -------------------------------------------------------------------------------
    @property
    def predictor(self) -> Predictor:
        """The predictive of the net as it is now: its label scale, variance map and sampler settings."""
        return self.predictor_with(self.mc)

    def predictor_with(self, mc: SamplerConfig) -> Predictor:
        """The same predictive under another app's sampler settings (evaluate's, drive's, export's)."""
        return Predictor(self.net, self.label_scale, self.recalibration, mc, self.method, self.novelty)

    @property
    def samples(self) -> int:
        """T for the current stage: `mc.val_samples` inside fit, else `mc.samples`."""
        fitting = self._trainer is not None and self.trainer.state.fn == "fit"
        return self.mc.val_samples if fitting else self.mc.samples

    def _reseed(self, stage: str) -> None:
        torch.manual_seed(derived_seed(self.seed, stage, self.current_epoch, self.global_rank))

    # ---- training -------------------------------------------------------------------------------
    def on_train_epoch_start(self) -> None:
        self._reseed("train")

    def on_fit_start(self) -> None:
        if self.channels_last:  # NHWC: oneDNN's and cuDNN's fast convolution layout, in fp32 and bf16 alike
            self.net.to(memory_format=torch.channels_last)

    def on_train_batch_start(self, batch: Batch, batch_idx: int) -> None:
        """Dropout curriculum: no noise for the first half of the warm-up steps, then a linear ramp.

        With keep probability 0.5 on every FC layer the network otherwise settles on a constant output (the
        noise it would carry costs more than the signal it could fit) before it has learned any features.
        Counted in optimiser steps, so the curriculum is the same amount of learning on any data size.
        """
        if self.dropout_warmup_steps <= 0:
            return
        scale = min(1.0, max(0.0, 2.0 * self.global_step / self.dropout_warmup_steps - 1.0))
        for layer in stochastic_layers(self.net):
            layer.warmup = scale

    def training_step(self, batch: Batch, batch_idx: int) -> torch.Tensor | None:
        x, y, _ = batch
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        out = self.net(x).float()
        loss = self.method.loss(out, y / self.label_scale)
        # All DDP ranks decide together: one rank skipping backward alone would hang the others' all-reduce.
        if not self.trainer.strategy.reduce_boolean_decision(bool(torch.isfinite(loss)), all=True):
            self.diverged = True
            self.diverged_epoch = self.current_epoch + 1
            self.trainer.should_stop = True
            return None
        point = self.method.point(out.detach())  # logged as MSE in (1/m)^2, like the validation loss
        mse = nn.functional.mse_loss(point, y / self.label_scale) * self.label_scale**2
        self.train_loss.update(mse)
        self.log("train/loss", mse, on_step=True, on_epoch=False, batch_size=len(y))
        # The bar shows the optimiser's loss (MSE / label RMS^2, ~1 for predict-zero): 1/m^2 reads 0.000.
        self.log("loss", loss.detach(), on_step=True, on_epoch=False, prog_bar=True, logger=False)
        return loss

    def on_train_epoch_end(self) -> None:
        if self.train_loss.update_count:
            value = float(self.train_loss.compute())
            self.log("train/loss_epoch", value, sync_dist=False)
            self.history["train_loss"].append(value)
        self.train_loss.reset()

    # ---- evaluation -----------------------------------------------------------------------------
    def on_validation_epoch_start(self) -> None:
        self._reseed("val" if self.trainer.state.fn == "fit" else "val-final")

    def on_test_epoch_start(self) -> None:
        self._reseed("test")

    def _evaluation_step(self, batch: Batch, stage: str) -> None:
        x, y, index = batch
        p = self.predictor.predictive(x, self.samples)
        self.gatherers[stage].update(index, y, p.mean, p.var, p.parts)

    def validation_step(self, batch: Batch, batch_idx: int) -> None:
        self._evaluation_step(batch, "val")

    def test_step(self, batch: Batch, batch_idx: int) -> None:
        self._evaluation_step(batch, "test")

    def on_validation_epoch_end(self) -> None:
        self._summarise("val")

    def on_test_epoch_end(self) -> None:
        self._summarise("test")

    def _summarise(self, stage: str) -> None:
        arrays = self.gatherers[stage].compute()
        self.gatherers[stage].reset()
        fitting = self.trainer.state.fn == "fit"
        target, mean, raw_var = arrays["target"], arrays["mean"], arrays["var"]
        if stage == "val" and not fitting:
            tau = self.mc.tau_inv
            self.recalibrations = {k: fit_recalibration(k, target, mean, raw_var, tau) for k in KINDS}
            self.recalibration = self.recalibrations[self.mc.recalibration]
        var = self.recalibration.variance(raw_var)
        parts = {name: arrays[name] for name in self.method.parts}
        metrics = self.recalibration.metrics(target, mean, raw_var) | {
            "tau_inv": self.tau_inv,
            "n": int(len(target)),
        }
        metrics |= {name: float(np.mean(v)) if len(v) else None for name, v in parts.items()}
        loss = float(np.mean((target - mean) ** 2)) if len(target) else math.nan
        # Every rank computed these from the same gathered split: the DDP mean is the value itself.
        sync = self.trainer.world_size > 1
        self.log(f"{stage}/loss", loss, sync_dist=sync)
        self.log_dict(
            {f"{stage}/{k}": float(v) for k, v in metrics.items() if v is not None and k != "n"},
            sync_dist=sync,
        )
        if self.trainer.sanity_checking:
            return
        if fitting:
            self.history["val_loss"].append(loss)
            return
        self.results[stage] = {
            "metrics": metrics,
            "baselines": baseline_rmse(target, float(self.train_label_mean)),
            "curves": split_curves(target, mean, var),
            "arrays": {
                "index": arrays["index"],
                "target": target,
                "mean": mean,
                "var": var,
                "var_raw": raw_var,
                **parts,
            },
            "recalibrated": {k: r.metrics(target, mean, raw_var) for k, r in self.recalibrations.items()},
        }

    @property
    def tau_inv(self) -> float:
        return self.recalibration.tau_inv

    # ---- optimisation and checkpoints -----------------------------------------------------------
    def configure_optimizers(self) -> Any:
        optimizer = self.optimizer_factory(params=self.parameters())
        # every step moves the weights the sampler keeps cast; a fused step leaves no version trace
        optimizer.register_step_post_hook(lambda *_: forget_weights(self.net))
        if self.scheduler_factory is None:
            return optimizer
        if "total_steps" in inspect.signature(self.scheduler_factory).parameters:  # a per-step schedule
            scheduler = self.scheduler_factory(optimizer=optimizer, total_steps=self._total_steps())
            return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
        scheduler = self.scheduler_factory(optimizer=optimizer)
        return {
            "optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler, "monitor": "val/loss", "interval": "epoch"},
        }

    def _total_steps(self) -> int:
        return max(1, int(self.trainer.estimated_stepping_batches))

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["bayesdrive"] = {
            "history": self.history,
            "tau_inv": self.tau_inv,
            "recalibration": self.recalibration.params(),
            "config": self.run_config,
        }

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        state = checkpoint.get("bayesdrive", {})
        if self._trainer is not None and self.trainer.state.fn != "fit":
            return  # evaluating a checkpoint: keep this run's history and fitted tau
        self.history = {k: list(v) for k, v in state.get("history", self.history).items()}
        if "calibration" in state:
            self.calibration = calibration_arrays(state["calibration"])
        if "novelty" in state:
            self.novelty = NoveltyScorer.from_state(state["novelty"])  # None for an earlier scorer
        if "recalibration" in state:
            self.recalibration = Recalibration.from_params(state["recalibration"])
        elif state.get("tau_inv"):
            self.recalibration = Recalibration("tau", tau_inv=float(state["tau_inv"]))
        config = state.get("config", self.run_config)
        self.run_config = upgrade_run_config(config) if config else config
