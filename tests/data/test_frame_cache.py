"""The decoded-frame cache: built once, reused by later runs, and one build when two processes race."""

import multiprocessing as mp
import time
from pathlib import Path

import numpy as np
from logfixtures import load_log, write_jpeg, write_sim_log

from bayesdrive.data.cache import cached_arrays
from bayesdrive.data.readers import UdacitySim


def _slow_build(counter: str) -> dict[str, np.ndarray]:
    with open(counter, "a") as f:
        f.write("built\n")
    time.sleep(1.0)  # both processes are inside cached_arrays while the first one builds
    return {"x": np.arange(1000, dtype=np.int64)}


def _race(cache: str, counter: str, out: str) -> None:
    arrays = cached_arrays(cache, "race", {"v": 1}, lambda: _slow_build(counter))
    np.save(out, np.asarray(arrays["x"]))


def test_two_processes_building_the_same_entry_build_it_once(tmp_path: Path) -> None:
    ctx = mp.get_context("fork")
    counter = tmp_path / "count.txt"
    procs = [
        ctx.Process(target=_race, args=(str(tmp_path / "c"), str(counter), str(tmp_path / f"{i}.npy")))
        for i in range(2)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    assert counter.read_text().count("built") == 1
    for i in range(2):
        np.testing.assert_array_equal(np.load(tmp_path / f"{i}.npy"), np.arange(1000))
    entries = [p.name for p in (tmp_path / "c").iterdir() if p.is_dir()]
    assert len(entries) == 1 and entries[0].startswith("race-")  # no temporary folder left behind


def test_log_frames_are_decoded_once_and_reused(tmp_path: Path, monkeypatch) -> None:
    root = write_sim_log(tmp_path / "log", n=8)
    first = load_log(UdacitySim(root=str(root)), tmp_path / "cache", crop=(60, 25))
    import bayesdrive.data.logsource as logsource

    def fail(*args, **kwargs):
        raise AssertionError("decoded again")

    monkeypatch.setattr(logsource, "decode_into", fail)
    again = load_log(UdacitySim(root=str(root)), tmp_path / "cache", crop=(60, 25))
    assert isinstance(again.images, np.memmap)
    np.testing.assert_array_equal(first.images, again.images)
    # Another crop is another entry; so is a rewritten image file.
    monkeypatch.undo()
    load_log(UdacitySim(root=str(root)), tmp_path / "cache", crop=(50, 25))
    image = sorted((root / "IMG").iterdir())[0]
    write_jpeg(image, 320, 160, seed=99)
    changed = load_log(UdacitySim(root=str(root)), tmp_path / "cache", crop=(60, 25))
    assert not np.array_equal(changed.images[0], first.images[0])
    assert len([p for p in (tmp_path / "cache").iterdir() if p.name.startswith("logs-")]) == 3


def test_worker_processes_decode_the_same_frames(tmp_path: Path) -> None:
    root = write_sim_log(tmp_path / "log", n=10)
    one = load_log(UdacitySim(root=str(root)), tmp_path / "a", crop=(60, 25), workers=1)
    two = load_log(UdacitySim(root=str(root)), tmp_path / "b", crop=(60, 25), workers=2)
    np.testing.assert_array_equal(np.asarray(one.images), np.asarray(two.images))
