"""Deep ensembles (Lakshminarayanan et al. 2017): M members trained in one job as one batched network.

`EnsembleNet` lays the M members side by side: the first convolution is one conv with M times the filters,
every later convolution a grouped conv (groups = M), every FC layer one batched matmul over the members,
so forward and backward are single computations of M-wide layers, not M loops. Each member starts from
its own He initialisation and sees the same batches; the loss is the sum of the members' own losses, so
each member's gradient is the one it would get alone. Members may carry dropout (MC dropout over each)
and a noise head (`head: gaussian_head`). The predictive is the mixture of all members and passes: the
variance of their means plus the mean of their variances where they have a noise head.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from bayesdrive.errors import ConfigError, check
from bayesdrive.mc.dropout import stochastic_layers
from bayesdrive.methods.base import Method, Predictive
from bayesdrive.methods.mc_dropout import MCDropout


class MemberLinear(nn.Module):
    """M independent linear layers applied to (N, M, in) as one batched matmul."""

    def __init__(self, layers: list[nn.Linear]) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.stack([lin.weight.detach().t() for lin in layers]))  # (M, in, out)
        self.bias = nn.Parameter(torch.stack([lin.bias.detach() for lin in layers]).unsqueeze(1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x.transpose(0, 1), self.weight).transpose(0, 1)


def _grouped_conv(convs: list[nn.Conv2d], first: bool) -> nn.Conv2d:
    """The members' convolutions as one: shared input for the first, one group per member after it."""
    c = convs[0]
    members = len(convs)
    in_ch = c.in_channels if first else c.in_channels * members
    conv = nn.Conv2d(
        in_ch, c.out_channels * members, c.kernel_size, c.stride, c.padding, c.dilation,
        groups=1 if first else members,
    )  # fmt: skip
    with torch.no_grad():
        conv.weight.copy_(torch.cat([m.weight for m in convs]))
        conv.bias.copy_(torch.cat([m.bias for m in convs]))
    return conv


class EnsembleNet(nn.Module):
    """M copies of a SteeringNet-shaped network (features: conv/ReLU/noise triples; head: Flatten, then
    linear/ReLU/noise triples, then the output linear) in one forward: (N, C, H, W) -> (N, M[, K])."""

    def __init__(self, template: nn.Module, members: int) -> None:
        super().__init__()
        nets = [template] + [copy.deepcopy(template) for _ in range(members - 1)]
        for net in nets[1:]:
            net.reset_parameters()  # type: ignore[operator]
        self.members = members
        self.input_shape = getattr(template, "input_shape", None)
        feats = [list(net.features) for net in nets]  # type: ignore[arg-type]
        layers: list[nn.Module] = []
        for i in range(0, len(feats[0]), 3):
            layers += [_grouped_conv([f[i] for f in feats], i == 0), nn.ReLU(inplace=True)]
            layers.append(copy.deepcopy(feats[0][i + 2]))
        self.features = nn.Sequential(*layers)
        heads = [list(net.head)[1:] for net in nets]  # type: ignore[arg-type]
        layers = []
        for i in range(0, len(heads[0]) - 1, 3):
            layers += [MemberLinear([h[i] for h in heads]), nn.ReLU(inplace=True)]
            layers.append(copy.deepcopy(heads[0][i + 2]))
        layers.append(MemberLinear([h[-1] for h in heads]))
        self.head = nn.Sequential(*layers)

    @property
    def stochastic(self) -> bool:
        return bool(stochastic_layers(self))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = self.features(x)
        a = a.reshape(a.shape[0], self.members, -1)  # member m's channels are block m: its own flatten
        return self.head(a).squeeze(-1)


def _pooled(out: torch.Tensor, member_dim: int) -> torch.Tensor:
    """The members folded into the leading dim, member-major: (B, M, ...) -> (M B, ...) in training,
    (T, B, M, ...) -> (M T, B, ...) for the predictive (every member's passes as passes)."""
    return out.movedim(member_dim, 0).flatten(0, 1)


class Ensemble(Method):
    """M members of the `head` method; the predictive pools every member's T passes."""

    name = "ensemble"
    exportable = False  # EnsembleNet's batched members are not declared blocks of the sampler

    def __init__(self, members: int = 5, head: Method | None = None) -> None:
        check(members >= 2, "method.members", ">= 2 (one member is not an ensemble)", members)
        self.members, self.head = int(members), head or MCDropout()
        self.outputs, self.parts = self.head.outputs, self.head.parts

    def adapt(self, net: nn.Module) -> nn.Module:
        if getattr(net, "residual", False) or getattr(net, "spectral_norm", None) is not None:
            raise ConfigError(
                "method=ensemble batches plain conv and linear layers: it does not take "
                "model.net.residual=true or model.net.spectral_norm"
            )
        return EnsembleNet(self.head.adapt(net), self.members)

    def loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return self.head.loss(_pooled(out, 1), y.repeat(self.members)) * self.members

    def point(self, out: torch.Tensor) -> torch.Tensor:
        return self.head.point(out).mean(-1)

    def predictive(self, out: torch.Tensor, scale: torch.Tensor | float) -> Predictive:
        return self.head.predictive(_pooled(out, 2), scale)
