"""What a novelty score reads: the frame's own statistics and each hidden layer's pooled pre-activation.

`frame` is the network's input summarised by what a camera's conditions change: per channel its level,
contrast, edge energy (mean |gradient|: blur lowers it, noise raises it) and fine-detail energy (mean
|Laplacian|), the colour saturation's level and spread (haze and dusk wash it out) and a coarse
brightness histogram (darkness, glare). Cheap (no network pass), readable, and immune to the collapse
that makes a dark frame's deeper features sit at the centre of the training cloud.

Pre-activation, not the ReLU's output: a dark or low-contrast frame pushes a map's pre-activation below
zero, where the ReLU hides how far (its output collapses towards 0, near the training cloud's floor). A
conv layer gives each map's mean and standard deviation over positions (2 C values: level and contrast);
a fully connected layer its whole pre-activation vector. Layers are named in forward order, `frame`,
`conv1`... then `fc1`..., the output layer excluded. The pass is deterministic (dropout off), one per frame.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import torch
from torch import nn

from bayesdrive.errors import ConfigError
from bayesdrive.mc.dropout import mc_dropout


def _is_linear(module: nn.Module) -> bool:
    """A linear layer, also a parametrised one (spectral norm) or the ensemble's batched MemberLinear."""
    return isinstance(module, nn.Linear) or isinstance(getattr(module, "weight", None), nn.Parameter)


FRAME = "frame"
HISTOGRAM_BINS = 8


def frame_statistics(x: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) network input in [-1, 1] -> (B, 22) statistics of the frame itself, float32."""
    x = x.detach().float()
    dx, dy = x[..., :, 1:] - x[..., :, :-1], x[..., 1:, :] - x[..., :-1, :]
    centre = x[..., 1:-1, 1:-1]
    laplacian = x[..., 1:-1, 2:] + x[..., 1:-1, :-2] + x[..., 2:, 1:-1] + x[..., :-2, 1:-1] - 4 * centre
    flat = x.flatten(2)
    saturation = (x.amax(1) - x.amin(1)).flatten(1)
    brightness = ((x.mean(1).flatten(1) + 1) * (HISTOGRAM_BINS / 2)).long().clamp_(0, HISTOGRAM_BINS - 1)
    histogram = nn.functional.one_hot(brightness, HISTOGRAM_BINS).float().mean(1)
    return torch.cat(
        [
            flat.mean(2),
            flat.std(2, unbiased=False),
            (dx.abs().flatten(2).mean(2) + dy.abs().flatten(2).mean(2)) / 2,
            laplacian.abs().flatten(2).mean(2),
            saturation.mean(1, keepdim=True),
            saturation.std(1, unbiased=False, keepdim=True),
            histogram,
        ],
        1,
    )


def tapped_layers(net: nn.Module) -> dict[str, nn.Module]:
    """Name -> affine op of every hidden layer (`features`: conv1..., `head`: fc1...; the output excluded)."""
    convs = [m for m in getattr(net, "features", ()) if isinstance(m, nn.Conv2d)]
    head = [m for m in getattr(net, "head", ()) if _is_linear(m)]
    if not convs and not head:
        raise ConfigError(f"novelty.layers: {type(net).__name__} has no `features` or `head` layers to read")
    return {f"conv{i + 1}": m for i, m in enumerate(convs)} | {
        f"fc{i + 1}": m for i, m in enumerate(head[:-1])
    }


def check_layers(net: nn.Module, layers: Sequence[str]) -> None:
    known = [FRAME, *tapped_layers(net)]
    for name in layers:
        if name not in known:
            raise ConfigError(
                f"novelty.layers: {name!r} is not a layer of {type(net).__name__} (it has {', '.join(known)})"
            )


def _pooled(out: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) -> (B, 2C) per-map mean and std; (B, ...) -> (B, D) flat."""
    out = out.detach().float()
    if out.dim() == 4:
        flat = out.flatten(2)
        return torch.cat([flat.mean(2), flat.std(2, unbiased=False)], 1)
    return out.flatten(1).clone()  # a copy: the in-place ReLU after the layer would clip a view


@torch.no_grad()
def layer_features(net: nn.Module, x: torch.Tensor, layers: Sequence[str]) -> dict[str, torch.Tensor]:
    """The features of `layers` for frames `x`: one deterministic pass in eval mode, float32."""
    check_layers(net, layers)
    ops = tapped_layers(net)
    found: dict[str, torch.Tensor] = {FRAME: frame_statistics(x)} if FRAME in layers else {}
    hooks = [
        ops[name].register_forward_hook(lambda _m, _i, out, name=name: found.__setitem__(name, _pooled(out)))
        for name in layers
        if name != FRAME
    ]
    if not hooks:  # the frame's own statistics only: no pass
        return found
    was_training = net.training
    try:
        net.eval()
        with mc_dropout(net, active=False):
            net(x.float())
    finally:
        net.train(was_training)
        for hook in hooks:
            hook.remove()
    return {name: found[name] for name in layers}


def loader_features(
    net: nn.Module, batches: Iterable, layers: Sequence[str]
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Features of every frame a loader yields (frame, label, index), float64, and the frames' indices."""
    parts: dict[str, list[torch.Tensor]] = {name: [] for name in layers}
    index: list[torch.Tensor] = []
    for x, _, j in batches:
        for name, f in layer_features(net, x, layers).items():
            parts[name].append(f)
        index.append(torch.as_tensor(j))
    if not index:
        return {name: np.zeros((0, 0)) for name in layers}, np.zeros(0, dtype=np.int64)
    return {n: torch.cat(v).double().numpy() for n, v in parts.items()}, torch.cat(index).numpy()
