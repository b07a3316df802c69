import pytest
import torch

from bayesdrive.metrics.collector import PredictionGatherer


def test_gathers_across_batches_sorted_and_once_per_frame() -> None:
    g = PredictionGatherer()
    g.update(
        torch.tensor([3, 1]), torch.tensor([0.3, 0.1]), torch.tensor([3.0, 1.0]), torch.tensor([0.03, 0.01])
    )
    # a padded duplicate of frame 1, as a distributed sampler produces
    g.update(
        torch.tensor([2, 1]), torch.tensor([0.2, 0.1]), torch.tensor([2.0, 1.0]), torch.tensor([0.02, 0.01])
    )
    out = g.compute()
    assert out["index"].tolist() == [1, 2, 3]
    assert out["target"].tolist() == pytest.approx([0.1, 0.2, 0.3])
    assert out["mean"].tolist() == [1.0, 2.0, 3.0]
