"""The frame cache built in chunks: the same bytes as one in-memory build, resumed after a kill, bad frames
named and dropped one by one, and JPEG reduced-size decoding within its stated tolerance."""

import io
import multiprocessing as mp
from pathlib import Path

import numpy as np
import pytest
from logfixtures import SHARED, write_ch2_evaluation, write_jpeg, write_sim_log

import bayesdrive.data.logsource as logsource
from bayesdrive.data import LogSource, Vehicle
from bayesdrive.data.preprocess import Preprocess
from bayesdrive.data.readers import UdacityCh2, UdacitySim
from bayesdrive.data.splits import SplitSpec
from bayesdrive.errors import DataError

CROP = Preprocess(60, 25)


def _source(root: Path, chunk: int = 3, workers: int = 1, **kw) -> LogSource:
    return LogSource(
        reader=UdacitySim(root=str(root)),
        vehicle=Vehicle(),
        preprocess=CROP,
        split=SplitSpec(block_s=5.0, gap_s=0.0),
        workers=workers,
        chunk_frames=chunk,
        **kw,
    )


def _entry(cache: Path) -> Path:
    (entry,) = [p for p in cache.iterdir() if p.is_dir()]
    return entry


def _npy_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


@pytest.mark.parametrize("workers", [1, 2])
def test_chunked_entry_is_byte_for_byte_the_in_memory_build(tmp_path: Path, workers: int) -> None:
    root = write_sim_log(tmp_path / "log", n=10)
    _source(root, chunk=3, workers=workers).load(str(tmp_path / "cache"))  # chunks of 3, 3, 3, 1
    refs = UdacitySim(root=str(root)).read().refs
    expected = np.stack([CROP(logsource.decode(r)) for r in refs])  # the whole log in memory
    entry = _entry(tmp_path / "cache")
    assert (entry / "frames.npy").read_bytes() == _npy_bytes(expected)
    assert (entry / "ok.npy").read_bytes() == _npy_bytes(np.ones(10, bool))
    assert (entry / "reason.npy").read_bytes() == _npy_bytes(np.array([""] * 10, dtype=str))
    assert sorted(p.name for p in entry.iterdir()) == ["frames.npy", "ok.npy", "reason.npy", "spec.json"]
    assert not list((tmp_path / "cache").glob(".*.partial"))


class Killed(Exception):
    pass


def test_a_killed_build_resumes_from_its_last_finished_chunk(tmp_path: Path, monkeypatch, caplog) -> None:
    root = write_sim_log(tmp_path / "log", n=10)
    _source(root, chunk=3).load(str(tmp_path / "whole"))
    decoded: list[str] = []
    real = logsource.decode

    def counting(ref, *args, **kwargs):
        if len(decoded) == 7:  # dies inside the third chunk: two chunks (6 frames) finished
            raise Killed
        decoded.append(ref)
        return real(ref, *args, **kwargs)

    monkeypatch.setattr(logsource, "decode", counting)
    with pytest.raises(Killed):
        _source(root, chunk=3).load(str(tmp_path / "cache"))
    (partial,) = (tmp_path / "cache").glob(".*.partial")
    assert sorted(p.name for p in (partial / "frames.chunks").iterdir()) == ["0.json", "1.json"]
    decoded.clear()
    caplog.set_level("INFO", logger="bayesdrive.data.logsource")
    again = _source(root, chunk=3).load(str(tmp_path / "cache"))
    assert "resuming the frame cache build: 4 of 10 frames left" in caplog.text
    assert "decoding: 4/4 frames" in caplog.text  # the progress line, in the log when not a terminal
    refs = UdacitySim(root=str(root)).read().refs
    assert decoded == refs[6:]  # only the missing chunks
    for name in ("frames.npy", "ok.npy", "reason.npy", "spec.json"):
        assert (_entry(tmp_path / "cache") / name).read_bytes() == (
            _entry(tmp_path / "whole") / name
        ).read_bytes()
    assert len(again.labels) == 10 and not list((tmp_path / "cache").glob(".*.partial"))


def test_another_chunk_size_starts_the_partial_build_over(tmp_path: Path, monkeypatch) -> None:
    root = write_sim_log(tmp_path / "log", n=6)
    real = logsource.decode
    calls = []

    def dying(ref, *args, **kwargs):
        calls.append(ref)
        if len(calls) == 4:
            raise Killed
        return real(ref, *args, **kwargs)

    monkeypatch.setattr(logsource, "decode", dying)
    with pytest.raises(Killed):
        _source(root, chunk=2).load(str(tmp_path / "cache"))
    monkeypatch.setattr(logsource, "decode", real)
    frames = _source(root, chunk=4).load(str(tmp_path / "cache"))
    refs = UdacitySim(root=str(root)).read().refs
    np.testing.assert_array_equal(frames.images, np.stack([CROP(real(r)) for r in refs]))


def _load_into(root: str, cache: str, out: str) -> None:
    frames = _source(Path(root), chunk=2, workers=1).load(cache)
    np.save(out, np.asarray(frames.images))


def test_concurrent_builders_of_one_log_wait_for_each_other(tmp_path: Path) -> None:
    root = write_sim_log(tmp_path / "log", n=12)
    ctx = mp.get_context("fork")
    procs = [
        ctx.Process(target=_load_into, args=(str(root), str(tmp_path / "c"), str(tmp_path / f"{i}.npy")))
        for i in range(2)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    np.testing.assert_array_equal(np.load(tmp_path / "0.npy"), np.load(tmp_path / "1.npy"))
    assert [p.name for p in (tmp_path / "c").iterdir() if p.is_dir()] == [_entry(tmp_path / "c").name]
    assert not list((tmp_path / "c").glob(".*.partial"))


def _corrupt_row_14(tmp_path: Path) -> tuple[Path, str]:
    root = write_sim_log(tmp_path / "log", n=20)  # chunks of 2: row 14 (CSV row 16) is in chunk 7 of 10
    bad = UdacitySim(root=str(root)).read().refs[14]
    Path(bad).write_bytes(Path(bad).read_bytes()[:200])  # truncated JPEG
    return root, bad


def test_a_corrupt_frame_in_chunk_7_of_10_is_named_with_file_and_row(tmp_path: Path) -> None:
    root, bad = _corrupt_row_14(tmp_path)
    with pytest.raises(DataError, match=r"driving_log\.csv row 16: image .*cannot be decoded") as err:
        _source(root, chunk=2, workers=2).load(str(tmp_path / "cache"))
    assert Path(bad).name in str(err.value) and "on_bad_frame=skip" in str(err.value)


def test_skip_drops_only_the_corrupt_frame_of_its_chunk(tmp_path: Path) -> None:
    root, bad = _corrupt_row_14(tmp_path)
    frames = _source(root, chunk=2, workers=2, on_bad_frame="skip").load(str(tmp_path / "cache"))
    refs = UdacitySim(root=str(root)).read().refs
    assert len(frames.labels) == 19 and [s["origin"] for s in frames.skipped] == [
        f"{root / 'driving_log.csv'} row 16"
    ]
    kept = [r for r in refs if r != bad]
    np.testing.assert_array_equal(
        np.asarray(frames.images), np.stack([CROP(logsource.decode(r)) for r in kept])
    )


@pytest.mark.parametrize(
    ("size", "crop", "scale"),
    [
        ((640, 480), (240, 40), 2),  # Udacity CH2 for 200x66: 320x100 after the crop at 1/2
        ((640, 480), (0, 0), 2),  # 1/4 would be 160 wide, under 200
        ((320, 160), (60, 25), 1),  # the simulator: 1/2 leaves 160x37
        ((1600, 1200), (400, 0), 8),
        ((1164, 874), (0, 0), 2),  # 874 is not a multiple of 4
        ((640, 480), (241, 40), 1),  # a crop off the reduced grid
    ],
)
def test_draft_scale_keeps_the_cropped_frame_at_least_the_network_input(size, crop, scale) -> None:
    assert Preprocess(*crop).draft_scale(size) == scale


def test_draft_decoding_of_jpegs_stays_within_the_stated_tolerance(tmp_path: Path) -> None:
    pre = Preprocess(240, 40)
    files = [tmp_path / f"{i}.jpg" for i in range(6)]
    for i, f in enumerate(files):
        write_jpeg(f, 640, 480, seed=i)
    files += sorted((SHARED / "udacity-ch2-first-half" / "center").glob("*.jpg"))[::100]  # real, if here
    for f in files:
        full, draft = logsource.decode(str(f), pre), logsource.decode(str(f), pre, draft=True)
        diff = np.abs(full.astype(int) - draft.astype(int))
        assert draft.shape == full.shape == (66, 200, 3)
        assert diff.mean() <= 1.5 and np.percentile(diff, 99) <= 8, f  # docs/DATA.md's tolerance
    png = tmp_path / "frame.png"
    write_jpeg(png, 640, 480)  # PNG has no reduced decoding: the same pixels
    np.testing.assert_array_equal(
        logsource.decode(str(png), pre, draft=True), logsource.decode(str(png), pre)
    )


def test_a_draft_cache_is_its_own_entry(tmp_path: Path) -> None:
    root = tmp_path / "ch2"
    write_ch2_evaluation(root, n=4, size=(640, 480))

    def source(draft: bool) -> LogSource:
        return LogSource(
            reader=UdacityCh2(root=str(root)),
            vehicle=Vehicle(),
            preprocess=Preprocess(240, 40),
            split=SplitSpec(by="time", block_s=0.5, gap_s=0.0),
            draft=draft,
        )

    full, draft = source(False).load(str(tmp_path / "c")), source(True).load(str(tmp_path / "c"))
    assert len([p for p in (tmp_path / "c").iterdir() if p.is_dir()]) == 2
    assert not np.array_equal(full.images, draft.images)
    assert np.abs(np.asarray(full.images, int) - np.asarray(draft.images, int)).mean() <= 1.5
