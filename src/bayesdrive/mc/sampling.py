"""MC-dropout sampling: T stochastic passes of a batch as a few large batched forwards.

Frames are processed in chunks of at most `chunk` stochastic passes; within a chunk every frame is
repeated T times (frame-major: row `b * T + t` is pass t of frame b) and each row gets its own masks.
For a network that declares its blocks (`mc_layers()`: conv/ReLU/noise blocks, then linear/ReLU/noise
blocks, as SteeringNet does) the passes run as a functional forward with explicit dtype and masks drawn
in float32 in a fixed order, so every algorithm and precision sees the same masks from the same seed.
Algorithms (`mc.algorithm`):

- `batched`: the first convolution (deterministic) runs once per frame, every later layer on all rows.
- `factored`: with per-channel (spatial) noise on conv1's output, conv2 of a masked input is the
  mask-weighted sum of conv2's per-input-channel partial convolutions; the partials cost one conv2 per
  frame, and each pass then costs a (T x C) @ (C x H*W*O) product instead of a full conv2.
- `auto`: `factored` where it applies, else `batched`; for a network without declared blocks, the generic
  path (the batch repeated through the module with its own dropout layers), said once in the log.

An explicit `batched` or `factored` that cannot run is an error, never a silent fallback.
"""

from __future__ import annotations

import contextlib
import copy
import logging
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from bayesdrive import stopping
from bayesdrive.errors import ConfigError, check
from bayesdrive.mc.dropout import StochasticDropout, mc_dropout

log = logging.getLogger(__name__)
ALGORITHMS = ("auto", "batched", "factored")


@dataclass
class SamplerConfig:
    """How the MC-dropout passes run: the one home of these defaults, beside the sampler they drive (every
    app's `mc` node extends it, bayesdrive.config)."""

    samples: int = 50  # T passes per frame
    chunk: int = 512  # passes per batched forward (bounds memory)
    precision: str = "auto"  # auto | fp32 | bf16 | fp16 (auto: bf16 where the hardware has it)
    channels_last: bool = True
    algorithm: str = "auto"  # auto | batched | factored (auto: factored where conv dropout is per channel)
    compile: bool = False  # torch.compile the sampler (a one-off compile per input shape)

    def __post_init__(self) -> None:
        for key in ("samples", "chunk"):
            check(getattr(self, key) >= 1, f"mc.{key}", ">= 1", getattr(self, key))
        check(
            self.precision in ("auto", "fp32", "bf16", "fp16"),
            "mc.precision",
            "one of auto, fp32, bf16, fp16",
            self.precision,
        )
        check(
            self.algorithm in ALGORITHMS,
            "mc.algorithm",
            f"one of {', '.join(ALGORITHMS)}",
            self.algorithm,
        )


def resolve_precision(precision: str, device: torch.device) -> torch.dtype | None:
    """`auto` picks bf16 where the hardware runs it fast (CUDA, or CPUs with bf16 units), else fp32."""
    if precision == "fp32":
        return None
    if precision == "bf16":
        return torch.bfloat16
    if precision == "fp16":
        return torch.float16
    if precision != "auto":
        raise ConfigError(f"mc.precision must be auto, fp32, bf16 or fp16, got {precision!r}")
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    if device.type == "cpu" and torch.backends.mkldnn.is_available() and cpu_has_bf16_units():
        return torch.bfloat16
    return None


def cpu_has_bf16_units(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """AVX512-BF16 or AMX on this CPU. oneDNN also calls bf16 supported on any AVX-512 CPU (Ice Lake,
    Skylake), where it is emulated and slower than fp32 (0.6x measured), so Linux reads the flags."""
    try:
        flags = set(Path(cpuinfo).read_text().split())
    except OSError:  # not Linux: oneDNN's own answer
        with contextlib.suppress(Exception):
            return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
        return False
    return bool(flags & {"avx512_bf16", "amx_bf16"})


# ---- network layout ---------------------------------------------------------------------------------
@dataclass
class Layer:
    """One affine op followed by ReLU (except the output layer) and an optional noise module."""

    op: nn.Conv2d | nn.Linear
    relu: bool
    noise: StochasticDropout | None


def noise_of(module: nn.Module) -> StochasticDropout | None:
    """A block's noise module: None for Identity or keep probability 1 (no noise)."""
    if isinstance(module, StochasticDropout):
        return module if module.keep_prob < 1.0 else None
    if isinstance(module, nn.Identity):
        return None
    raise TypeError(f"a block's noise must be a StochasticDropout or Identity, got {type(module).__name__}")


def declared_layers(net: nn.Module) -> list[Layer] | None:
    """The blocks a network declares (`mc_layers()`: convs, then linears), or None where it declares none."""
    declare = getattr(net, "mc_layers", None)
    layers = None if declare is None else declare()
    return None if layers is None else list(layers)


def _convs(layers: list[Layer]) -> list[Layer]:
    return [layer for layer in layers if isinstance(layer.op, nn.Conv2d)]


def factored_applies(convs: list[Layer]) -> bool:
    """conv2 can be factored when conv1's noise is per channel (or absent) and conv2 is a plain conv."""
    if len(convs) < 2 or convs[1].op.groups != 1:
        return False
    noise = convs[0].noise
    return noise is None or noise.per_channel


_FELL_BACK: set[str] = set()


def resolve_algorithm(algorithm: str, net: nn.Module) -> str:
    """The algorithm that runs: `auto` -> factored where it applies, `generic` for a net without blocks."""
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"mc.algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    layers = declared_layers(net)
    if layers is None:
        if algorithm != "auto":
            raise ConfigError(
                f"mc.algorithm={algorithm} needs a network that declares its blocks (mc_layers)"
            )
        name = type(net).__name__
        if name not in _FELL_BACK:
            _FELL_BACK.add(name)
            log.info("mc.algorithm=auto: %s declares no blocks, sampling through its own modules", name)
        return "generic"
    if algorithm == "factored" and not factored_applies(_convs(layers)):
        raise ConfigError("mc.algorithm=factored needs per-channel (spatial) dropout on the conv layers")
    if algorithm == "auto":
        return "factored" if factored_applies(_convs(layers)) else "batched"
    return algorithm


# ---- weights in the compute dtype, cached across calls ------------------------------------------------
Weights = list[tuple[torch.Tensor, torch.Tensor | None]]
_PREPARED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def forget_weights(net: nn.Module) -> None:
    """Drop `net`'s cast weights and copies. Needed where parameters change without a version bump: a
    fused optimiser step (torch.optim.Adam(fused=True)) updates them in place and leaves `_version` alone."""
    _PREPARED.pop(net, None)


def _cached(net: nn.Module, key: object, tensors: list[torch.Tensor], build: Callable[[], object]) -> Any:
    """`build()`, kept per network and key; rebuilt when one of `tensors` changed (version or storage)."""
    stamp = tuple((t._version, t.data_ptr()) for t in tensors)
    cache = _PREPARED.setdefault(net, {})
    hit = cache.get(key)
    if hit is None or hit[0] != stamp:
        hit = cache[key] = (stamp, build())
    return hit[1]


def _layout(op: nn.Module, w: torch.Tensor) -> torch.Tensor:
    return w.t().contiguous() if isinstance(op, nn.Linear) else w


def prepared_weights(net: nn.Module, layers: list[Layer], dtype: torch.dtype) -> Weights:
    """(weight, bias) per layer in `dtype`; recast only when a parameter changed (its version moved).

    Linear weights are stored transposed and contiguous, (in, out): addmm on that layout is several
    times faster on CPU than F.linear's transposed view in bf16.
    """
    params = [(layer.op.weight, layer.op.bias) for layer in layers]
    # stamped by the stored tensors: a parametrised weight (spectral norm) is a fresh tensor per access
    stored = [t for layer in layers for t in (*layer.op.parameters(), *layer.op.buffers())]
    return _cached(
        net,
        dtype,
        stored,
        lambda: [
            (_layout(layer.op, w.detach().to(dtype)), None if b is None else b.detach().to(dtype))
            for layer, (w, b) in zip(layers, params, strict=True)
        ],
    )


def prepared_net(net: nn.Module, dtype: torch.dtype | None, channels_last: bool) -> nn.Module:
    """`net` with its parameters in `dtype` and convolution weights channels_last, for the generic path;
    rebuilt only when a parameter or buffer changed (its version moved).

    Under autocast the outputs equal the original's bit for bit (autocast casts every conv/matmul operand
    to `dtype` anyway), but the weights are cast once, not on every call: at batch 1 the per-call casts
    were half the time of a 5-member ensemble's forward (the FC weights are ~50 MB in float32).
    """
    if dtype is None and not channels_last:
        return net

    def cast() -> nn.Module:
        twin = copy.deepcopy(net).requires_grad_(False)
        twin = twin if dtype is None else twin.to(dtype)
        return twin.to(memory_format=torch.channels_last) if channels_last else twin

    twin = _cached(net, ("net", dtype, channels_last), [*net.parameters(), *net.buffers()], cast)
    for mine, theirs in zip(net.modules(), twin.modules(), strict=True):  # mode, keep_prob, warm-up
        theirs.__dict__.update(_settings(mine))
    return twin


def _settings(module: nn.Module) -> dict[str, object]:
    """A module's plain settings (train mode, a dropout's keep probability and warm-up), not its state."""
    return {k: v for k, v in vars(module).items() if isinstance(v, bool | int | float | str)}


# ---- masks ------------------------------------------------------------------------------------------
def _conv_hw(op: nn.Conv2d, hw: tuple[int, int]) -> tuple[int, int]:
    return tuple(  # type: ignore[return-value]
        (hw[i] + 2 * op.padding[i] - op.dilation[i] * (op.kernel_size[i] - 1) - 1) // op.stride[i] + 1
        for i in range(2)
    )


def draw_masks(layers: list[Layer], rows: int, hw: tuple[int, int], device: torch.device) -> list:
    """Noise per layer for `rows` passes, in float32, in layer order (None where a layer has none)."""
    like = torch.empty(0, device=device)
    masks = []
    for layer in layers:
        op = layer.op
        if isinstance(op, nn.Conv2d):
            hw = _conv_hw(op, hw)
            channels, spatial = op.out_channels, hw
        else:
            channels, spatial = op.out_features, ()
        if layer.noise is None:
            masks.append(None)
            continue
        shape = (
            (rows, channels, *([1] * len(spatial))) if layer.noise.per_channel else (rows, channels, *spatial)
        )
        masks.append(layer.noise.draw(torch.Size(shape), like))
    return masks


# ---- the functional forward --------------------------------------------------------------------------
def _activate(z: torch.Tensor, relu: bool, mask: torch.Tensor | None) -> torch.Tensor:
    if relu:
        z = z.relu_()
    if mask is None:
        return z
    rows, channels = z.shape[:2]
    if z.dim() == 4 and z.is_contiguous(memory_format=torch.channels_last) and mask.shape[2:] == (1, 1):
        # a per-channel mask over an NHWC map: as a (rows, pixels, C) product it is vectorised along C
        # (the 4-D broadcast was 1.6x slower in bf16 on this CPU)
        z.permute(0, 2, 3, 1).view(rows, -1, channels).mul_(mask.view(rows, 1, channels))
        return z
    return z.mul_(mask)


def partials_weight(weight: torch.Tensor) -> torch.Tensor:
    """conv2's weight (O, Cin, kh, kw) as a grouped conv's (Cin * O, 1, kh, kw): group c gives the partials
    of input channel c through all O filters."""
    return weight.transpose(0, 1).reshape(-1, 1, *weight.shape[2:])


def _factored_conv2(
    op: nn.Conv2d,
    weight: torch.Tensor,
    bias: torch.Tensor | None,
    h: torch.Tensor,
    m: torch.Tensor,
    channels_last: bool,
) -> torch.Tensor:
    """conv2(m * h) + b for each row of masks m (frames * copies, Cin), from per-input-channel partials of h.

    The partials are one grouped convolution (group c: input channel c through all of conv2's filters),
    stacked with a last (Cin + 1)-th slice holding the bias; a ones column on m then adds the bias inside
    the mixing GEMM's own accumulation instead of in a pass over its large output. The bias slice is
    broadcast from the partials' own shape, so a traced graph (export) keeps the batch dynamic.
    """
    frames, cin = h.shape[:2]
    copies, cout = m.shape[0] // frames, op.out_channels
    partials = F.conv2d(h, partials_weight(weight), None, op.stride, op.padding, op.dilation, groups=cin)
    out_h, out_w = partials.shape[2:]
    pixels = out_h * out_w
    if channels_last:  # stack (F, Cin + 1, L, O): each pass's sum comes out NHWC
        parts = partials.permute(0, 2, 3, 1).reshape(frames, pixels, cin, cout).transpose(1, 2)
        shape = (1, 1, 1, cout)
    else:  # stack (F, Cin + 1, O, L): NCHW
        parts = partials.reshape(frames, cin, cout, pixels)
        shape = (1, 1, cout, 1)
    slot = parts[:, :1]
    b = torch.zeros_like(slot) if bias is None else bias.view(shape).expand_as(slot)
    stack = torch.cat([parts, b], dim=1)
    m = torch.cat([m, m.new_ones(m.shape[0], 1)], dim=1).view(frames, copies, cin + 1)
    z = torch.matmul(m, stack.view(frames, cin + 1, -1))  # (F, copies, L * O)
    if channels_last:
        return z.view(frames * copies, out_h, out_w, cout).permute(0, 3, 1, 2)
    return z.view(frames * copies, cout, out_h, out_w)


MaskSource = Callable[[int, torch.Tensor], "torch.Tensor | None"]


def _per_row(out: torch.Tensor) -> torch.Tensor:
    """(rows,) for a one-output net, else (rows, outputs...): what each pass emits per frame."""
    return out.reshape(-1) if out.shape[1:].numel() == 1 else out


def sampled_forward(
    layers: list[Layer],
    weights: Weights,
    x: torch.Tensor,
    masks: list | MaskSource,
    copies: int,
    factored: bool,
    channels_last: bool,
) -> torch.Tensor:
    """(frames * copies[, outputs]) outputs, frame-major, of `copies` passes of each frame of `x` with
    these masks.

    `x`, `weights` and `masks` are in the compute dtype; conv layers first, then linear layers. `masks` is
    one per layer (None: no noise), or a source `mask(i, z)` asked for layer i's noise on activation z
    (the exported graph draws its noise that way, shaped like the activation).
    """
    mask = masks if callable(masks) else lambda i, z: masks[i]
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    convs = [i for i, layer in enumerate(layers) if isinstance(layer.op, nn.Conv2d)]
    w, b = weights[0]
    a = F.conv2d(
        x, w, b, layers[0].op.stride, layers[0].op.padding, layers[0].op.dilation, layers[0].op.groups
    ).relu_()  # deterministic: once per frame
    start = 1
    if factored:
        m = mask(0, a[:, :, :1, :1].repeat_interleave(copies, dim=0))
        if m is None:
            m = torch.ones(a.shape[0] * copies, a.shape[1], dtype=a.dtype, device=a.device)
        z = _factored_conv2(layers[1].op, *weights[1], a, m.reshape(m.shape[0], -1), channels_last)
        a, start = _activate(z, True, mask(1, z)), 2
    else:
        a = a.repeat_interleave(copies, dim=0)
        a = _activate(a, False, mask(0, a))
    for i in range(start, len(layers)):
        layer, (w, b) = layers[i], weights[i]
        op = layer.op
        if i in convs:
            z = F.conv2d(a, w, b, op.stride, op.padding, op.dilation, op.groups)
        else:
            a = a if a.dim() == 2 else a.reshape(a.shape[0], -1)
            z = a @ w if b is None else torch.addmm(b, a, w)
        a = _activate(z, layer.relu, mask(i, z))
    return _per_row(a.float())


_COMPILED: dict[str, object] = {}


def _compiled_forward() -> object:
    """sampled_forward through torch.compile, built once per process (dynamo recompiles per shape)."""
    if "forward" not in _COMPILED:
        _COMPILED["forward"] = torch.compile(sampled_forward, dynamic=False)
    return _COMPILED["forward"]


def _layered_chunk(
    net: nn.Module,
    layers: list[Layer],
    x: torch.Tensor,
    copies: int,
    factored: bool,
    dtype: torch.dtype,
    channels_last: bool,
    compiled: bool = False,
) -> torch.Tensor:
    masks = draw_masks(layers, x.shape[0] * copies, tuple(x.shape[2:]), x.device)
    masks = [None if m is None else m.to(dtype) for m in masks]
    forward = _compiled_forward() if compiled else sampled_forward
    weights = prepared_weights(net, layers, dtype)
    return forward(layers, weights, x.to(dtype), masks, copies, factored, channels_last)  # type: ignore[operator]


def _generic_chunk(
    net: nn.Module, x: torch.Tensor, copies: int, dtype: torch.dtype | None, channels_last: bool
) -> torch.Tensor:
    """Any network: repeat the frames and let its own dropout modules draw the noise."""
    if channels_last and x.dim() == 4:
        x = x.contiguous(memory_format=torch.channels_last)
    net = prepared_net(net, dtype, channels_last and x.dim() == 4)
    autocast = torch.autocast(x.device.type, dtype=dtype) if dtype else contextlib.nullcontext()
    with mc_dropout(net), autocast:
        return _per_row(net(x.repeat_interleave(copies, dim=0)).float())


@torch.no_grad()
def mc_samples(
    net: nn.Module,
    x: torch.Tensor,
    samples: int,
    chunk: int = SamplerConfig.chunk,
    *,
    precision: str,
    channels_last: bool,
    algorithm: str = SamplerConfig.algorithm,
    compile: bool = SamplerConfig.compile,
) -> torch.Tensor:
    """T stochastic outputs per frame, (T, B) (or (T, B, outputs...) for a head), float32; dropout active,
    the net otherwise as it is.

    The sampler's `precision` holds inside a caller's autocast too (training's validation runs in one).
    A chunk holds `max(1, chunk // T)` frames with all their T passes (T > chunk splits the passes).
    Same seed, chunk and algorithm give the same masks whatever the precision or memory format.
    `precision` and `channels_last` have no default: `SamplerConfig` (bayesdrive.config) is their home.
    `compile` runs the layered forward through torch.compile (compiled once per input shape).
    """
    if samples < 1:
        raise ConfigError(f"mc.samples must be >= 1, got {samples}")
    if chunk < 1:
        raise ConfigError(f"mc.chunk must be >= 1, got {chunk}")
    run = resolve_algorithm(algorithm, net)
    dtype = resolve_precision(precision, x.device)
    layers = declared_layers(net) if run != "generic" else None
    frames_per_chunk = max(1, chunk // samples)
    copies_per_chunk = min(samples, chunk)
    outputs = []
    with torch.autocast(x.device.type, enabled=False):  # `precision` rules, not a caller's autocast
        for f0 in range(0, x.shape[0], frames_per_chunk):
            xs = x[f0 : f0 + frames_per_chunk]
            parts = []
            for t0 in range(0, samples, copies_per_chunk):
                stopping.check()  # a chunk is the MC draw's safe point: a stop waits one chunk at most
                copies = min(copies_per_chunk, samples - t0)
                if layers is None:
                    out = _generic_chunk(net, xs, copies, dtype, channels_last)
                else:
                    out = _layered_chunk(
                        net,
                        layers,
                        xs,
                        copies,
                        run == "factored",
                        dtype or torch.float32,
                        channels_last,
                        compile,
                    )
                parts.append(out.view(xs.shape[0], copies, *out.shape[1:]))
            outputs.append(torch.cat(parts, dim=1))
    return torch.cat(outputs, dim=0).transpose(0, 1).contiguous()
