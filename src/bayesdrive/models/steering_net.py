"""The paper's steering CNN: one camera frame to the inverse turning radius (1/m)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torch.nn.utils import parametrize
from torch.nn.utils.parametrizations import spectral_norm as spectral_norm_

from bayesdrive.config import DropoutConfig, KeepProb
from bayesdrive.errors import ConfigError
from bayesdrive.mc.dropout import make_dropout, stochastic_layers
from bayesdrive.mc.sampling import Layer, noise_of


def _conv_out(size: int, kernel: int, stride: int) -> int:
    return (size - kernel) // stride + 1


def _init_output(last: nn.Linear, gain: float = 1.0) -> None:
    nn.init.normal_(last.weight, std=gain / last.in_features**0.5)
    nn.init.zeros_(last.bias)


HEAD_GAIN = 0.1


class SteeringNet(nn.Module):
    """5 conv layers (5x5, strides 2,1,2,1,2) and 4 FC layers to one output, dropout after each hidden layer.

    `features` (the conv stack) and `head` (the FC stack) are kept apart so samplers can reuse the
    deterministic first convolution across MC samples; `mc_layers` declares the blocks they run.

    Two options keep the features distance-preserving, for the novelty scores (DDU, Mukhoti et al. 2023):
    `spectral_norm=c` rescales every hidden layer's weight to spectral norm c (torch's power-iteration
    parametrisation; for a conv, of its flattened kernel), bounding how much a layer can stretch
    distances; `residual=true` adds a projection shortcut around every hidden layer (a strided 1x1 conv of
    the centre crop, a bias-free linear), so nearby frames cannot collapse onto one point. A residual
    net declares no blocks: MC sampling runs through its modules and export refuses it.
    """

    def __init__(
        self,
        input_shape: Sequence[int] = (3, 66, 200),
        conv_channels: Sequence[int] = (24, 36, 48, 64, 64),
        conv_strides: Sequence[int] = (2, 1, 2, 1, 2),
        kernel_size: int = 5,
        fc_widths: Sequence[int] = (1164, 100, 50, 10),
        dropout_kind: str = DropoutConfig.kind,  # the dropout schema's defaults, held there once
        keep_prob_conv: float = KeepProb.conv,
        keep_prob_fc: float = KeepProb.fc,
        spectral_norm: float | None = None,
        residual: bool = False,
    ) -> None:
        super().__init__()
        if spectral_norm is not None and spectral_norm <= 0:
            raise ConfigError(f"model.net.spectral_norm must be > 0 or null, got {spectral_norm}")
        if len(conv_channels) != len(conv_strides):
            raise ConfigError(
                "model.net.conv_channels and model.net.conv_strides must have the same length, got "
                f"{len(conv_channels)} and {len(conv_strides)}"
            )
        in_ch, height, width = (int(v) for v in input_shape)
        layers: list[nn.Module] = []
        for out_ch, stride in zip(conv_channels, conv_strides, strict=True):
            layers += [
                nn.Conv2d(in_ch, out_ch, kernel_size, stride),
                nn.ReLU(inplace=True),
                make_dropout(dropout_kind, keep_prob_conv, spatial_input=True),
            ]
            in_ch = out_ch
            height, width = _conv_out(height, kernel_size, stride), _conv_out(width, kernel_size, stride)
            if height < 1 or width < 1:
                raise ConfigError(f"data.image_shape {list(input_shape)} is too small for the conv stack")
        self.features = nn.Sequential(*layers)
        head: list[nn.Module] = [nn.Flatten()]
        in_features = in_ch * height * width
        for width_fc in fc_widths:
            head += [
                nn.Linear(in_features, width_fc),
                nn.ReLU(inplace=True),
                make_dropout(dropout_kind, keep_prob_fc, spatial_input=False),
            ]
            in_features = width_fc
        head.append(nn.Linear(in_features, 1))
        self.head = nn.Sequential(*head)
        self.input_shape = (int(input_shape[0]), int(input_shape[1]), int(input_shape[2]))
        self.output_gain = 1.0  # std of the output layer's init x sqrt(fan-in); a head starts smaller
        self.flat_features = in_ch * height * width
        self.residual = bool(residual)
        self.shortcuts = nn.ModuleList(self._shortcuts(input_shape[0], kernel_size) if residual else [])
        self.reset_parameters()
        self.spectral_norm = spectral_norm
        if spectral_norm is not None:
            shortcuts = [m for m in self.shortcuts.modules() if isinstance(m, nn.Conv2d | nn.Linear)]
            for op in (*self._hidden_ops(), *shortcuts):
                spectral_norm_(op)  # first: parametrisations apply in the order registered
                parametrize.register_parametrization(op, "weight", Scaled(float(spectral_norm)))

    def _hidden_ops(self) -> list[nn.Module]:
        return [m for m in (*self.features, *self.head[:-1]) if isinstance(m, nn.Conv2d | nn.Linear)]

    def _shortcuts(self, in_ch: int, kernel: int) -> list[nn.Module]:
        out: list[nn.Module] = []
        for op in self._hidden_ops():
            if isinstance(op, nn.Conv2d):
                out.append(CroppedProjection(op.in_channels, op.out_channels, op.stride[0], kernel // 2))
            else:
                out.append(nn.Linear(op.in_features, op.out_features, bias=False))
        return out

    def reset_parameters(self) -> None:
        """He initialisation: with ten ReLU layers and no normalisation, PyTorch's default init shrinks the
        signal layer by layer, and plain SGD (the paper's optimiser) then barely moves the early layers."""
        for m in self.modules():
            if isinstance(m, nn.Conv2d | nn.Linear):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
        _init_output(self.head[-1], self.output_gain)

    def with_outputs(self, outputs: int) -> SteeringNet:
        """This net with `outputs` values per frame (an uncertainty head's parameters) instead of one.

        The head starts near zero (gain 0.1): every component a unit Gaussian at 0 with equal weight, so the
        predictive starts as predict-zero instead of at random means and variances of a few label RMS.
        """
        self.output_gain = HEAD_GAIN
        self.head[-1] = nn.Linear(self.head[-1].in_features, outputs)
        _init_output(self.head[-1], self.output_gain)
        return self

    def mc_layers(self) -> list[Layer] | None:
        """Each affine op with its ReLU and noise, in forward order: what the fast samplers and export run
        (None for a residual net: its shortcuts are not blocks of that form)."""
        if self.residual:
            return None
        convs, head = list(self.features), list(self.head)[1:-1]
        blocks = [
            Layer(op, True, noise_of(drop))
            for mods in (convs, head)
            for op, drop in zip(mods[0::3], mods[2::3], strict=True)
        ]
        return [*blocks, Layer(self.head[-1], False, None)]

    @property
    def stochastic(self) -> bool:
        return bool(stochastic_layers(self))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N,) curvatures in label scale, or (N, outputs) for a head with several values."""
        if not self.residual:
            return self.head(self.features(x)).squeeze(-1)
        blocks = [*zip(self.features[0::3], self.features[2::3], strict=True)]
        blocks += [*zip(self.head[1:-1:3], self.head[3:-1:3], strict=True)]
        for (op, noise), shortcut in zip(blocks, self.shortcuts, strict=True):
            if isinstance(op, nn.Linear) and x.dim() > 2:
                x = x.flatten(1)
            x = noise(torch.relu(op(x) + shortcut(x)))
        return self.head[-1](x).squeeze(-1)


class CroppedProjection(nn.Module):
    """The shortcut of a valid k x k conv of stride s: every s-th pixel of the centre crop (k // 2 pixels
    off each side), which lands on the conv's output grid, through a 1x1 conv. (Sliced, then made
    contiguous: a strided 1x1 conv of a sliced channels_last tensor hangs in oneDNN on CPU.)"""

    def __init__(self, in_ch: int, out_ch: int, stride: int, crop: int) -> None:
        super().__init__()
        self.proj = nn.Conv2d(in_ch, out_ch, 1, bias=False)
        self.crop, self.stride = crop, stride

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        c, s = self.crop, self.stride
        picked = x[:, :, c : x.shape[2] - c : s, c : x.shape[3] - c : s]
        layout = torch.channels_last if x.is_contiguous(memory_format=torch.channels_last) else None
        return self.proj(picked.contiguous(memory_format=layout or torch.contiguous_format))


class Scaled(nn.Module):
    """Multiplies a (spectrally normalised) weight by `coefficient`: spectral norm c instead of 1."""

    def __init__(self, coefficient: float) -> None:
        super().__init__()
        self.coefficient = coefficient

    def forward(self, weight: torch.Tensor) -> torch.Tensor:
        return self.coefficient * weight
