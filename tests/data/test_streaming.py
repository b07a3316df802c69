"""data.format=litdata: optimised splits round-trip, seeded order, disjoint rank shards, a 2-rank DDP job."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from litdata.utilities.env import _DistributedEnv

from bayesdrive.data import DrivingDataModule, FrameDataset, FrameSet
from bayesdrive.data.augment import Augment
from bayesdrive.data.streaming import FrameStream, stream_split
from bayesdrive.errors import DataError

N = 40  # frames: 30 train, 10 val (one chunk each)


@pytest.fixture(scope="module")
def frames() -> FrameSet:
    rng = np.random.default_rng(0)
    return FrameSet(
        images=rng.integers(0, 256, (N, 66, 200, 3), dtype=np.uint8),
        labels=rng.normal(0, 0.01, N).astype(np.float32),
        split=np.array(["train"] * 30 + ["val"] * 10),
        drive=np.repeat(np.arange(4), 10),
        time_s=np.tile(np.arange(10) * 0.1, 4),
    )


@pytest.fixture(scope="module")
def folder(frames: FrameSet, tmp_path_factory: pytest.TempPathFactory) -> str:
    return stream_split(frames, "train", frames.indices("train"), str(tmp_path_factory.mktemp("s")), "t")


def _local(frames: FrameSet, augment: Augment | None = None, color: str = "rgb") -> FrameDataset:
    return FrameDataset(frames, frames.indices("train"), augment, seed=5, color=color)


def _order(folder: str, frames: FrameSet, seed: int, epoch: int = 1, **kwargs) -> list[int]:
    stream = FrameStream(folder, _local(frames), shuffle=True, seed=seed, **kwargs)
    stream.set_epoch(epoch)
    return [index for _, _, index in stream]


def test_items_equal_the_local_dataset(frames: FrameSet, folder: str) -> None:
    local = _local(frames, color="yuv")
    stream = FrameStream(folder, local)
    assert len(stream) == len(local) == 30
    for pos in range(len(local)):
        image, label, index = stream[pos]
        want_image, want_label, want_index = local[pos]
        assert index == want_index == int(frames.indices("train")[pos])
        assert image.dtype == torch.float32 and image.shape == (3, 66, 200)
        torch.testing.assert_close(image, want_image, rtol=0, atol=0)
        torch.testing.assert_close(label, want_label, rtol=0, atol=0)


def test_augmentation_is_the_local_formats_of_the_same_epoch(frames: FrameSet, folder: str) -> None:
    """LitData's epoch 3 (from 1) is the local sampler's epoch 2: same (seed, epoch, frame) draws."""
    local = _local(frames, Augment(shift_px=10))
    stream = FrameStream(folder, local, augment_epochs=True, shuffle=True, seed=1)
    stream.set_epoch(3)
    position = {int(j): pos for pos, j in enumerate(local.indices)}
    seen = changed = 0
    for image, label, index in stream:
        want_image, want_label, _ = local[(position[index], 2)]
        torch.testing.assert_close(image, want_image, rtol=0, atol=0)
        torch.testing.assert_close(label, want_label, rtol=0, atol=0)
        seen, changed = seen + 1, changed + int(not torch.equal(image, local[position[index]][0]))
    assert seen == 30 and changed == 30


def test_same_seed_same_order_another_seed_another(frames: FrameSet, folder: str) -> None:
    first = _order(folder, frames, seed=3)
    assert sorted(first) == frames.indices("train").tolist()
    assert first != sorted(first)
    assert _order(folder, frames, seed=3) == first
    assert _order(folder, frames, seed=4) != first
    assert _order(folder, frames, seed=3, epoch=2) != first


@pytest.mark.parametrize(("shuffle", "drop_last"), [(False, False), (True, True)])
def test_ranks_read_disjoint_shards_that_cover_the_split(
    frames: FrameSet, folder: str, shuffle: bool, drop_last: bool
) -> None:
    shards = []
    for rank in range(2):
        stream = FrameStream(folder, _local(frames), shuffle=shuffle, seed=7, drop_last=drop_last)
        stream.distributed_env = _DistributedEnv(world_size=2, global_rank=rank, num_nodes=1)
        shards.append([index for _, _, index in stream])
    assert not set(shards[0]) & set(shards[1])
    assert len(shards[0]) == len(shards[1]) == 15  # 30 frames over 2 ranks: nothing to drop
    assert sorted(shards[0] + shards[1]) == frames.indices("train").tolist()


def test_split_is_written_once_and_reused(frames: FrameSet, tmp_path: Path) -> None:
    first = Path(stream_split(frames, "val", frames.indices("val"), str(tmp_path), "t"))
    stamp = (first / "index.json").stat().st_mtime_ns
    again = Path(stream_split(frames, "val", frames.indices("val"), str(tmp_path), "t"))
    assert again == first and (first / "index.json").stat().st_mtime_ns == stamp
    assert not [p for p in first.parent.iterdir() if p.name.startswith(".val.") and p.is_dir()]
    relabelled = FrameSet(**{**vars(frames), "labels": frames.labels + 1})  # smoothing, say: another key
    other = Path(stream_split(relabelled, "val", frames.indices("val"), str(tmp_path), "t"))
    assert other.parent != first.parent


def test_a_folder_without_its_index_is_rewritten(frames: FrameSet, tmp_path: Path) -> None:
    done = Path(stream_split(frames, "val", frames.indices("val"), str(tmp_path), "t"))
    (done / "index.json").unlink()
    again = Path(stream_split(frames, "val", frames.indices("val"), str(tmp_path), "t"))
    assert again == done and (done / "index.json").exists()
    assert [s[2] for s in FrameStream(str(done), _local(frames))] == frames.indices("val").tolist()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"format": "parquet"}, "data.format"), ({"format": "litdata", "rebalance": True}, "data.rebalance")],
)
def test_bad_format_is_one_line_naming_the_key(kwargs: dict, message: str) -> None:
    with pytest.raises(DataError, match=message) as err:
        DrivingDataModule(source=None, cache_dir="unused", **kwargs)  # type: ignore[arg-type]
    assert "\n" not in str(err.value)


def test_datamodule_loaders_stream_every_frame(frames: FrameSet, tmp_path: Path) -> None:
    class Source:
        name = "fixture"

        def load(self, cache_dir: str) -> FrameSet:
            return FrameSet(**{**vars(frames), "split": np.where(frames.drive == 2, "test", frames.split)})

    dm = DrivingDataModule(Source(), str(tmp_path), batch_size=8, eval_batch_size=4, format="litdata")
    index = torch.cat([batch[2] for batch in dm.eval_dataloader("val")]).tolist()
    assert index == dm.frames.indices("val").tolist()  # eval: in order, unshuffled
    train = torch.cat([batch[2] for batch in dm.train_dataloader()]).tolist()
    assert sorted(train) == dm.frames.indices("train").tolist() and train != sorted(train)
    assert (tmp_path / "stream").is_dir()


def test_eval_loader_reads_the_whole_split_on_every_rank(
    frames: FrameSet, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Apps read `eval_dataloader` outside the Trainer on each rank; the Trainer's val loader is sharded."""

    class Source:
        def load(self, cache_dir: str) -> FrameSet:
            return FrameSet(**{**vars(frames), "split": np.where(frames.drive == 2, "test", frames.split)})

    dm = DrivingDataModule(Source(), str(tmp_path), eval_batch_size=4, format="litdata")
    val = dm.load_frames().indices("val").tolist()
    shards = []
    for rank in range(2):
        monkeypatch.setattr(_DistributedEnv, "detect", classmethod(lambda cls, r=rank: cls(2, r, 1)))
        assert torch.cat([b[2] for b in dm.eval_dataloader("val")]).tolist() == val
        shards.append(torch.cat([b[2] for b in dm.val_dataloader()]).tolist())
    assert not set(shards[0]) & set(shards[1]) and sorted(shards[0] + shards[1]) == val  # 4 + 6: by batch


@pytest.mark.slow
def test_two_rank_ddp_job_streams_its_splits(tmp_path: Path) -> None:
    from test_distributed import SPLIT_FRAMES, TINY_DDP, _run_app

    _run_app("trainer=ddp_cpu", "data.format=litdata", *TINY_DDP, "mc.samples=2", cwd=tmp_path)
    (run_dir,) = (tmp_path / "outputs" / "runs").glob("*/*")
    record = json.loads((run_dir / "metrics.json").read_text())
    assert record["status"] == "completed"
    for split in ("val", "test"):  # each frame of the split once over both ranks' shards
        assert record[split]["n"] == SPLIT_FRAMES
        assert math.isfinite(record[split]["rmse"])
        index = np.load(run_dir / "predictions" / f"{split}.npz")["index"]
        assert len(index) == len(np.unique(index)) == SPLIT_FRAMES
