"""A trained network's `Predictor` as one file for the car: frames in, (mean, variance) out, T passes inside.

The exported graph runs conv1 once per frame and draws its dropout noise with `rand_like`/`randn_like`
(ONNX RandomUniformLike/RandomNormalLike), because in-place `bernoulli_` on a fresh tensor, as the
training modules draw it, has no ONNX form. The noise has the same distribution as the training
modules' (Bernoulli keep mask scaled by 1/p, or N(1, (1-p)/p)), per element or per feature map. Where
conv1's noise is per channel, conv2 is factored as in the eager sampler: one grouped convolution per
frame gives the per-input-channel partials, and each pass's conv2 is their mask-weighted sum (a MatMul).
The blocks are the ones the network declares (`mc_layers`); the moments and the variance map are the
predictor's own (`predictor.tensor_moments`, `recalibration.scaled_variance`).
"""

from __future__ import annotations

import copy
import os
from pathlib import Path

import torch
import torch.nn.functional as F
from omegaconf import DictConfig
from torch import nn

from bayesdrive.checkpoints import load_predictor
from bayesdrive.config import ConfigError
from bayesdrive.dropout import GaussianDropout, StochasticDropout
from bayesdrive.metrics.recalibration import scaled_variance
from bayesdrive.predictor import Predictor, tensor_moments
from bayesdrive.records import atomic_path
from bayesdrive.sampling import declared_layers, factored_applies, partials_weight

FORMATS = ("onnx", "torchscript")
SUFFIX = {"onnx": ".onnx", "torchscript": ".pt"}
# noise kinds (literals below, as TorchScript reads no module globals): 0 none, 1 Bernoulli, 2 Gaussian


def _noise_code(noise: StochasticDropout | None) -> tuple[int, bool, float]:
    if noise is None:
        return 0, False, 1.0
    kind = 2 if isinstance(noise, GaussianDropout) else 1
    return kind, bool(noise.per_channel), float(noise.keep_prob)


class MCPredictor(nn.Module):
    """(B, C, H, W) frames normalised to [-1, 1] -> (mean, var), each (B,), in 1/m.

    `var` is the population variance of the T passes under the run's recalibration (`var_scale` x var +
    `tau_inv`), as `Predictor.predict` reports it.
    """

    def __init__(
        self,
        net: nn.Module,
        samples: int,
        label_scale: float = 1.0,
        tau_inv: float = 0.0,
        var_scale: float = 1.0,
    ) -> None:
        super().__init__()
        layers = declared_layers(net)
        if layers is None:
            name = type(net).__name__
            raise ValueError(f"export needs a network that declares its blocks (mc_layers), got {name}")
        if samples < 1:
            raise ValueError(f"samples must be >= 1, got {samples}")
        convs = [layer for layer in layers if isinstance(layer.op, nn.Conv2d)]
        fcs = layers[len(convs) :]
        self.input_shape = tuple(int(v) for v in getattr(net, "input_shape", ()))
        if len(self.input_shape) != 3:
            raise ValueError("export needs the network's input_shape (C, H, W)")
        self.convs = nn.ModuleList([copy.deepcopy(layer.op) for layer in convs])
        self.fcs = nn.ModuleList([copy.deepcopy(layer.op) for layer in fcs])
        codes = [_noise_code(layer.noise) for layer in convs + fcs]
        self.kinds = [c[0] for c in codes]
        self.per_channel = [c[1] for c in codes]
        self.keep = [c[2] for c in codes]
        self.relu = [True] * (len(codes) - 1) + [False]
        self.samples = int(samples)
        self.factored = factored_applies(convs)
        conv2 = convs[1].op if len(convs) > 1 else convs[0].op  # a one-conv net never factors
        self.register_buffer("partials_weight", partials_weight(conv2.weight.detach()).clone())
        self.register_buffer("conv2_bias", _bias(conv2))
        self.conv2_geometry = (list(conv2.stride), list(conv2.padding), list(conv2.dilation))
        self.label_scale = float(label_scale)
        self.tau_inv, self.var_scale = float(tau_inv), float(var_scale)
        self.eval()

    def _multiplier(self, ref: torch.Tensor, i: int) -> torch.Tensor:
        """Layer i's noise, shaped like `ref` (ones where the layer has none)."""
        kind, keep = self.kinds[i], self.keep[i]
        if kind == 0:
            return torch.ones_like(ref)
        if kind == 1:
            return (torch.rand_like(ref) < keep).to(ref.dtype) / keep
        return torch.randn_like(ref) * ((1.0 - keep) / keep) ** 0.5 + 1.0

    def _noise(self, a: torch.Tensor, i: int) -> torch.Tensor:
        if self.kinds[i] == 0:
            return a
        return a * self._multiplier(a[:, :, :1, :1] if self.per_channel[i] else a, i)

    def _copies(self, a: torch.Tensor) -> torch.Tensor:
        """T copies of each frame, frame-major."""
        c, h, w = a.shape[1], a.shape[2], a.shape[3]
        return a.unsqueeze(1).expand(-1, self.samples, -1, -1, -1).reshape(-1, c, h, w)

    def _factored_conv2(self, h: torch.Tensor) -> torch.Tensor:
        """conv2 of every pass's masked conv1 output, before its ReLU, from per-channel partials of h."""
        frames, channels = h.shape[0], h.shape[1]
        stride, padding, dilation = self.conv2_geometry
        partials = F.conv2d(h, self.partials_weight, None, stride, padding, dilation, channels)
        out_h, out_w = partials.shape[2], partials.shape[3]
        masks = self._multiplier(self._copies(h[:, :, :1, :1]), 0).reshape(frames, self.samples, channels)
        z = torch.matmul(masks, partials.reshape(frames, channels, -1))
        return z.reshape(frames * self.samples, -1, out_h, out_w) + self.conv2_bias.view(1, -1, 1, 1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        i = 0
        a = x
        for conv in self.convs:
            if i == 0:  # conv1 is deterministic: once per frame
                a = torch.relu(conv(a))
                a = self._factored_conv2(a) if self.factored else self._noise(self._copies(a), 0)
            elif i == 1 and self.factored:  # conv2 already ran
                a = self._noise(torch.relu(a), 1)
            else:
                a = self._noise(torch.relu(conv(a)), i)
            i += 1
        a = a.flatten(1)
        for fc in self.fcs:
            a = fc(a)
            if self.relu[i]:
                a = torch.relu(a)
            a = self._noise(a, i)
            i += 1
        mean, var = tensor_moments(a.reshape(-1, self.samples).t() * self.label_scale)
        return mean, scaled_variance(var, self.var_scale, self.tau_inv)


def _bias(conv: nn.Conv2d) -> torch.Tensor:
    if conv.bias is None:
        return torch.zeros(conv.out_channels)
    return conv.bias.detach().clone()


def export_model(predictor: Predictor, samples: int | None = None) -> MCPredictor:
    """The graph of a trained network's predictive: its blocks, label scale and fitted variance map."""
    if not predictor.method.exportable:
        name = predictor.method.name
        raise ConfigError(f"export traces method=mc_dropout networks only, got method={name}")
    recal = predictor.recalibration
    t = int(samples if samples is not None else predictor.mc.samples)
    return MCPredictor(predictor.net, t, float(predictor.label_scale), recal.tau_inv, recal.var_scale)


def export(model: MCPredictor, path: str | os.PathLike, fmt: str, opset: int = 17) -> Path:
    """Write `model` as ONNX or TorchScript; the file appears only once complete (atomic rename)."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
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
        else:
            torch.jit.save(torch.jit.script(model), str(tmp))
    return path


def export_checkpoint(cfg: DictConfig) -> Path:
    """`python export.py`: check the config, rebuild the checkpoint's module, write its MC predictor."""
    if cfg.format not in FORMATS:
        raise ConfigError(f"format must be one of {', '.join(FORMATS)}, got {cfg.format!r}")
    if cfg.samples is not None and int(cfg.samples) < 1:
        raise ConfigError(f"samples must be >= 1, got {cfg.samples}")
    if not Path(cfg.ckpt).is_file():
        raise ConfigError(f"ckpt {cfg.ckpt} is not a file")
    try:
        model = export_model(load_predictor(cfg.ckpt), cfg.samples)
    except (ValueError, KeyError, RuntimeError) as err:
        raise ConfigError(f"ckpt {cfg.ckpt}: {err}") from err
    out = Path(cfg.output or Path(cfg.paths.output_dir) / f"steering_mc{SUFFIX[cfg.format]}")
    return export(model, out, cfg.format, opset=int(cfg.opset))
