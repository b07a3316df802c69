import torch
from torch import nn

from bayesdrive.mc.dropout import BernoulliDropout, SpatialBernoulliDropout
from bayesdrive.models import SteeringNet


def test_layer_layout_matches_the_paper() -> None:
    net = SteeringNet(dropout_kind="spatial", keep_prob_conv=0.9, keep_prob_fc=0.5)
    convs = [m for m in net.features if isinstance(m, nn.Conv2d)]
    assert [c.out_channels for c in convs] == [24, 36, 48, 64, 64]
    assert [c.stride for c in convs] == [(2, 2), (1, 1), (2, 2), (1, 1), (2, 2)]
    assert all(c.kernel_size == (5, 5) for c in convs)
    linears = [m for m in net.head if isinstance(m, nn.Linear)]
    assert [lin.out_features for lin in linears] == [1164, 100, 50, 10, 1]
    assert linears[0].in_features == 64 * 2 * 19  # 66x200 after the five convolutions
    conv_drop = [m for m in net.features if isinstance(m, SpatialBernoulliDropout)]
    fc_drop = [m for m in net.head if type(m) is BernoulliDropout]
    assert [d.keep_prob for d in conv_drop] == [0.9] * 5
    assert [d.keep_prob for d in fc_drop] == [0.5] * 4
    # dropout follows every hidden layer, never the output
    assert isinstance(net.head[-1], nn.Linear)


def test_output_is_one_value_per_frame_and_none_is_deterministic() -> None:
    net = SteeringNet(dropout_kind="none").train()
    x = torch.randn(3, 3, 66, 200)
    assert net(x).shape == (3,)
    assert torch.equal(net(x), net(x))
    assert not net.stochastic


def test_other_input_sizes_and_widths_are_configurable() -> None:
    net = SteeringNet(input_shape=(3, 80, 160), conv_channels=(8, 8, 8, 8, 8), fc_widths=(32, 16))
    assert net(torch.randn(2, 3, 80, 160)).shape == (2,)
    assert len([m for m in net.head if isinstance(m, nn.Linear)]) == 3
