"""Training augmentation: label-consistent, and a function of (seed, epoch, frame) only."""

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from bayesdrive.data import FrameDataset, FrameSet
from bayesdrive.data.augment import Augment, shift_columns
from bayesdrive.data.datamodule import EpochShuffleSampler
from bayesdrive.data.labels import inverse_density_weights, smoothed_training_labels

PLAIN = Augment(flip_p=0.0, brightness=0.0, contrast=0.0, hue=0.0, shadow_p=0.0)


def image(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 255, (66, 200, 3), dtype=np.uint8)


def test_flip_mirrors_the_frame_and_negates_the_label() -> None:
    flip = Augment(flip_p=1.0, brightness=0.0, contrast=0.0, hue=0.0, shadow_p=0.0)
    x = image()
    out, label = flip(x, 0.0123, np.random.default_rng(0))
    np.testing.assert_array_equal(out, x[:, ::-1])
    assert label == -0.0123


def test_lateral_shift_corrects_the_label() -> None:
    shift = Augment(
        flip_p=0.0,
        brightness=0.0,
        contrast=0.0,
        hue=0.0,
        shadow_p=0.0,
        shift_px=10,
        shift_curvature_per_px=0.001,
    )
    x = image()
    out, label = shift(x, 0.0, np.random.default_rng(4))
    dx = round(-label / 0.001)
    assert dx != 0
    np.testing.assert_array_equal(out, shift_columns(x.astype(np.float32), dx).astype(np.uint8))


def test_photometric_jitter_keeps_the_label_and_changes_pixels() -> None:
    aug = Augment(flip_p=0.0, shadow_p=1.0)
    out, label = aug(image(), 0.01, np.random.default_rng(1))
    assert label == 0.01 and out.dtype == np.uint8 and not np.array_equal(out, image())


def _frames(n: int = 12) -> FrameSet:
    rng = np.random.default_rng(0)
    return FrameSet(
        images=rng.integers(0, 255, (n, 66, 200, 3), dtype=np.uint8),
        labels=rng.normal(0, 0.01, n).astype(np.float32),
        split=np.full(n, "train"),
        drive=np.zeros(n),
        time_s=np.arange(n, dtype=float),
    )


def _epoch_batches(workers: int, epoch: int) -> list[torch.Tensor]:
    frames = _frames()
    ds = FrameDataset(frames, np.arange(12), augment=Augment(), seed=5)
    sampler = EpochShuffleSampler(12, seed=5, with_epoch=True)
    sampler.set_epoch(epoch)
    loader = DataLoader(ds, batch_size=4, sampler=sampler, num_workers=workers)
    return [torch.cat([b[0].flatten(), b[1]]) for b in loader]


def test_augmentation_is_independent_of_worker_processes() -> None:
    inline, workers = _epoch_batches(0, epoch=3), _epoch_batches(2, epoch=3)
    for a, b in zip(inline, workers, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    other_epoch = _epoch_batches(0, epoch=4)
    assert not torch.equal(inline[0], other_epoch[0])


def test_same_frame_same_epoch_same_draw_whatever_its_position() -> None:
    ds = FrameDataset(_frames(), np.arange(12), augment=Augment(), seed=5)
    torch.testing.assert_close(ds[(7, 2)][0], ds[(7, 2)][0], rtol=0, atol=0)
    assert not torch.equal(ds[(7, 2)][0], ds[(7, 3)][0])
    assert torch.equal(ds[7][0], FrameDataset(_frames(), np.arange(12))[7][0])  # eval: no augmentation


def test_rebalancing_weights_equalise_curvature_bins() -> None:
    labels = np.concatenate([np.zeros(90), np.full(10, 0.05)])
    w = inverse_density_weights(labels, bins=5)
    assert w.sum() == pytest.approx(1.0)
    assert w[labels == 0].sum() == pytest.approx(w[labels == 0.05].sum())
    sampler = EpochShuffleSampler(100, seed=0, weights=w)
    drawn = np.asarray(list(iter(sampler)))
    assert 0.35 < np.mean(drawn >= 90) < 0.65  # the rare curve is now drawn about half the time
    assert list(iter(sampler)) == list(iter(EpochShuffleSampler(100, seed=0, weights=w)))


def test_label_smoothing_averages_training_runs_and_keeps_evaluation_labels_raw() -> None:
    t = np.arange(40) * 0.1
    t[20:] += 5.0  # a second run after a gap
    spikes = np.where(np.arange(40) % 5 == 0, 1.0, 0.0).astype(np.float32)
    split = np.array(["train"] * 30 + ["val"] * 10)
    frames = FrameSet(
        images=np.zeros((40, 2, 2, 3), np.uint8),
        labels=spikes,
        split=split,
        drive=np.zeros(40, dtype=int),
        time_s=t,
    )
    smooth = smoothed_training_labels(frames, window_s=0.45)  # 5 frames: one spike in each window
    assert np.allclose(smooth[2:18], 0.2)  # inside the first run
    assert np.array_equal(smooth[30:], spikes[30:])  # validation untouched
    assert smooth[19] == pytest.approx(np.mean(spikes[17:20]))  # the run ends at the gap
