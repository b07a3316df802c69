"""A trained network's `Predictor` as one file for the car: frames in, (mean, variance) out, T passes inside.

The graph is a trace of the sampler's own forward (`sampling.sampled_forward`: conv1 once per frame,
conv2 factored where conv1's noise is per channel, the network's declared blocks), with one difference:
each layer's noise is drawn shaped like its activation by the dropout module's `draw_like`
(`rand_like`/`randn_like`, ONNX RandomUniformLike/RandomNormalLike), because a fresh tensor's
`bernoulli_`, as the sampler draws it, has no ONNX form. The moments and the variance map are the
predictor's own: the method's predictive of the T passes (MC dropout's moments, a head's mixture of
its passes' distributions) and `recalibration.scaled_variance`.
"""

from __future__ import annotations

import copy
import logging
import os
from pathlib import Path

import torch
from hydra.errors import InstantiationException
from omegaconf import DictConfig
from torch import nn

from bayesdrive.config import EXPORT_FORMATS, validate_export
from bayesdrive.errors import ConfigError, check, input_error, unwrapped_input_errors
from bayesdrive.mc.sampling import declared_layers, factored_applies, prepared_weights, sampled_forward
from bayesdrive.methods import MCDropout, Method
from bayesdrive.metrics.recalibration import scaled_variance
from bayesdrive.models.checkpoints import load_predictor
from bayesdrive.models.predictor import Predictor
from bayesdrive.records import atomic_path

SUFFIX = {"onnx": ".onnx", "torchscript": ".pt"}

log = logging.getLogger(__name__)


class MCPredictor(nn.Module):
    """(B, C, H, W) frames normalised to [-1, 1] -> (mean, var), each (B,), in 1/m.

    `var` is the method's predictive variance of the T passes (MC dropout: their population variance)
    under the run's recalibration (`var_scale` x var + `tau_inv`), as `Predictor.predict` reports it.
    """

    def __init__(
        self,
        net: nn.Module,
        samples: int,
        label_scale: float = 1.0,
        tau_inv: float = 0.0,
        var_scale: float = 1.0,
        method: Method | None = None,
    ) -> None:
        super().__init__()
        if declared_layers(net) is None:
            name = type(net).__name__
            raise ConfigError(f"ckpt: export needs a network declaring its blocks (mc_layers), got {name}")
        check(samples >= 1, "samples", ">= 1", samples)
        self.input_shape = tuple(int(v) for v in getattr(net, "input_shape", ()))
        if len(self.input_shape) != 3:
            raise ConfigError("ckpt: export needs the network's input_shape (C, H, W)")
        self.net = copy.deepcopy(net).float().eval()
        self.layers = declared_layers(self.net)
        self.factored = factored_applies([la for la in self.layers if isinstance(la.op, nn.Conv2d)])
        self.samples = int(samples)
        self.label_scale = float(label_scale)
        self.tau_inv, self.var_scale = float(tau_inv), float(var_scale)
        self.method = method or MCDropout()
        self.eval()

    def _mask(self, i: int, z: torch.Tensor) -> torch.Tensor | None:
        noise = self.layers[i].noise
        return None if noise is None else noise.draw_like(z)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        weights = prepared_weights(self.net, self.layers, torch.float32)
        out = sampled_forward(self.layers, weights, x, self._mask, self.samples, self.factored, False)
        passes = out.reshape(-1, self.samples, *out.shape[1:]).transpose(0, 1)  # (T, B[, values])
        p = self.method.predictive(passes, self.label_scale)
        return p.mean, scaled_variance(p.var, self.var_scale, self.tau_inv)


def export_model(predictor: Predictor, samples: int | None = None) -> MCPredictor:
    """The graph of a trained network's predictive: its blocks, label scale and fitted variance map."""
    method = predictor.method
    if not method.exportable:
        raise ConfigError(f"method={method.name} has no exportable forward (its network declares no blocks)")
    recal = predictor.recalibration
    t = int(samples if samples is not None else predictor.mc.samples)
    return MCPredictor(predictor.net, t, float(predictor.label_scale), recal.tau_inv, recal.var_scale, method)


def export(model: MCPredictor, path: str | os.PathLike, fmt: str, opset: int = 17) -> Path:
    """Write `model` as ONNX or TorchScript; the file appears only once complete (atomic rename)."""
    check(fmt in EXPORT_FORMATS, "format", f"one of {', '.join(EXPORT_FORMATS)}", fmt)
    path = Path(path)
    example = torch.zeros(2, *model.input_shape)
    with atomic_path(path) as tmp:
        if fmt == "onnx":
            torch.onnx.export(
                model,
                (example,),
                str(tmp),
                dynamo=False,
                opset_version=opset,
                input_names=["frames"],
                output_names=["mean", "var"],
                dynamic_axes={"frames": {0: "batch"}, "mean": {0: "batch"}, "var": {0: "batch"}},
            )
        else:  # traced, not scripted: the sampler's forward is plain Python over the declared blocks
            torch.jit.save(torch.jit.trace(model, (example,), check_trace=False), str(tmp))
    return path


@unwrapped_input_errors()
def export_checkpoint(cfg: DictConfig) -> Path:
    """`python export.py`: check the config, rebuild the checkpoint's module, write its MC predictor."""
    validate_export(cfg)
    if not Path(cfg.ckpt).is_file():
        raise ConfigError(f"ckpt {cfg.ckpt} is not a file")
    try:
        predictor = load_predictor(cfg.ckpt)
        model = export_model(predictor, cfg.samples)
    except (ValueError, KeyError, RuntimeError, InstantiationException) as err:  # a config it cannot rebuild
        reason = " ".join(str(input_error(err) or err).split())
        raise ConfigError(f"ckpt {cfg.ckpt}: {reason}") from err
    if predictor.novelty is not None:
        log.warning(
            "export: the graph holds the MC mean and variance only; the checkpoint's novelty scorer is "
            "not exported (evaluate.py and drive.py read it from the checkpoint)"
        )
    out = Path(cfg.output or Path(cfg.paths.output_dir) / f"steering_mc{SUFFIX[cfg.format]}")
    return export(model, out, cfg.format, opset=int(cfg.opset))
