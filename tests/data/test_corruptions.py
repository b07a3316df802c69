"""Image corruptions: seeded and deterministic, same dtype and shape, labels untouched through a LogSource,
the darkening families monotone, the window, the cache keys, and one-line errors naming the key."""

from pathlib import Path

import numpy as np
import pytest
from logfixtures import write_sim_log

pytest.importorskip("imagecorruptions")
pytest.importorskip("albumentations")

from bayesdrive.config import check_renamed  # noqa: E402
from bayesdrive.data import LogSource, SyntheticSource, Vehicle  # noqa: E402
from bayesdrive.data.corruptions import (  # noqa: E402
    DETERMINISTIC,
    FAMILIES,
    CorruptionConfig,
    corrupt,
    drive_clock,
    with_corruption,
)
from bayesdrive.data.preprocess import Preprocess  # noqa: E402
from bayesdrive.data.readers import UdacitySim  # noqa: E402
from bayesdrive.data.splits import SplitSpec  # noqa: E402
from bayesdrive.errors import ConfigError  # noqa: E402


def _image(height: int = 32, width: int = 48) -> np.ndarray:
    rng = np.random.default_rng(0)
    ramp = np.linspace(20, 235, width)[None, :, None] * np.ones((height, 1, 3))
    return np.clip(ramp + rng.normal(0, 15, ramp.shape), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("name", [n for n in FAMILIES if n != "glass_blur"])  # glass_blur: seconds a frame
def test_every_family_is_seeded_deterministic_and_keeps_dtype_and_shape(name: str) -> None:
    image = _image()
    state = np.random.get_state()[1].copy()
    a, b, other = (corrupt(image, name, 3, seed) for seed in (1, 1, 2))
    assert a.dtype == np.uint8 and a.shape == image.shape
    assert np.array_equal(a, b)
    assert not np.array_equal(a, image)
    assert np.array_equal(np.random.get_state()[1], state)  # numpy's global state is left as it was
    assert np.array_equal(a, other) == (name in DETERMINISTIC)


def test_glass_blur_is_seeded_on_a_small_frame() -> None:
    image = _image(32, 32)
    a, b, other = (corrupt(image, "glass_blur", 1, seed) for seed in (1, 1, 2))
    assert a.shape == image.shape and np.array_equal(a, b) and not np.array_equal(a, other)


@pytest.mark.parametrize("name", ["darken", "gamma"])
def test_darkening_families_darken_more_with_every_severity(name: str) -> None:
    image = _image()
    means = [float(image.mean())] + [float(corrupt(image, name, s, 0).mean()) for s in range(1, 6)]
    assert all(a > b for a, b in zip(means, means[1:], strict=False)), means


def test_darken_halves_linear_light_per_stop_and_gamma_keeps_black_and_white() -> None:
    grey = np.full((32, 32, 3), 188, np.uint8)  # sRGB 188: linear light 0.5
    assert abs(int(corrupt(grey, "darken", 1, 0)[0, 0, 0]) - 137) <= 1  # linear 0.25 -> sRGB 137
    ends = np.zeros((32, 32, 3), np.uint8)
    ends[:, 16:] = 255
    assert np.array_equal(corrupt(ends, "gamma", 5, 0), ends)


def test_bad_name_severity_and_window_are_one_line_naming_the_key() -> None:
    cases = [
        ({"name": "darkness"}, "corruption.name must be one of none, gaussian_noise"),
        ({"name": "darken", "severity": 6}, "corruption.severity must be an integer in 1..5"),
        ({"name": "darken", "severity": 0}, "corruption.severity"),
        ({"name": "darken", "start_s": 20.0, "end_s": 10.0}, "corruption.end_s must be > corruption.start_s"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ConfigError, match=message) as err:
            CorruptionConfig(**kwargs)
        assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="corruption must be one of none, .*darken.*, got 'darkn'"):
        check_renamed(["corruption=darkn"])
    check_renamed(["corruption=darken", "corruption.severity=3"])


def _source(root: Path, corruption=None, workers: int = 1, chunk: int = 4) -> LogSource:
    return LogSource(
        reader=UdacitySim(root=str(root)),
        vehicle=Vehicle(),
        preprocess=Preprocess(60, 25, height=33, width=100),
        split=SplitSpec(block_s=5.0, gap_s=0.0),
        workers=workers,
        chunk_frames=chunk,
        corruption=corruption,
    )


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_sim_log(tmp_path_factory.mktemp("log"), n=12)  # one frame a second


def test_a_corrupted_log_keeps_its_labels_and_gets_its_own_cache_entry(sim_log: Path, tmp_path: Path) -> None:
    clean = _source(sim_log).load(str(tmp_path))
    dark = _source(sim_log, {"name": "darken", "severity": 4}).load(str(tmp_path))
    assert np.array_equal(dark.labels, clean.labels)
    assert np.array_equal(dark.split, clean.split) and np.array_equal(dark.time_s, clean.time_s)
    assert float(np.asarray(dark.images).mean()) < 0.6 * float(np.asarray(clean.images).mean())
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 2
    again = _source(sim_log, CorruptionConfig("darken", 4)).load(str(tmp_path))
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 2  # the same settings: the same entry
    assert np.array_equal(np.asarray(again.images), np.asarray(dark.images))
    _source(sim_log, {"name": "none", "severity": 5}).load(str(tmp_path))  # none: the clean entry
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 2
    _source(sim_log, {"name": "darken", "severity": 4, "seed": 1}).load(str(tmp_path))
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 3


def test_corrupted_frames_do_not_depend_on_workers_or_chunks(sim_log: Path, tmp_path: Path) -> None:
    c = {"name": "gaussian_noise", "severity": 2}
    one = _source(sim_log, c, workers=1, chunk=12).load(str(tmp_path / "a"))
    two = _source(sim_log, c, workers=2, chunk=5).load(str(tmp_path / "b"))
    assert np.array_equal(np.asarray(one.images), np.asarray(two.images))


def test_the_window_corrupts_only_the_frames_inside_it(sim_log: Path, tmp_path: Path) -> None:
    clean = _source(sim_log).load(str(tmp_path))
    window = {"name": "gamma", "severity": 5, "start_s": 3.0, "end_s": 7.0}
    part = _source(sim_log, window).load(str(tmp_path))
    clock = drive_clock(clean.drive, clean.time_s)
    inside = (clock >= 3.0) & (clock < 7.0)
    assert 0 < inside.sum() < len(inside)
    same = np.array([np.array_equal(a, b) for a, b in zip(part.images, clean.images, strict=True)])
    assert np.array_equal(same, ~inside)


def test_splits_corrupt_only_their_frames_and_key_the_entry(sim_log: Path, tmp_path: Path) -> None:
    clean = _source(sim_log).load(str(tmp_path))
    test_only = _source(sim_log, {"name": "gamma", "severity": 5, "splits": ["test"]}).load(str(tmp_path))
    assert 0 < (clean.split == "test").sum() < len(clean.split)
    same = np.array([np.array_equal(a, b) for a, b in zip(test_only.images, clean.images, strict=True)])
    assert np.array_equal(same, clean.split != "test")
    _source(sim_log, {"name": "gamma", "severity": 5}).load(str(tmp_path))  # every split: its own entry
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 3
    with pytest.raises(ConfigError, match="corruption.splits must be a list of train, val, test"):
        CorruptionConfig("gamma", 5, splits=["holdout"])


def test_drive_clock_counts_from_each_drives_first_frame() -> None:
    clock = drive_clock(np.array(["a", "a", "b", "b"]), np.array([100.0, 101.5, 7.0, 9.0]))
    assert np.allclose(clock, [0.0, 1.5, 0.0, 2.0])


def test_the_synthetic_world_corrupts_its_rendered_frames_and_keeps_the_clean_entry(tmp_path: Path) -> None:
    world = dict(train_drives=1, val_drives=1, test_drives=1, frames_per_drive=3, height=33, width=100)
    clean = SyntheticSource(**world).load(str(tmp_path))
    fogged = SyntheticSource(**world, corruption={"name": "fog", "severity": 4}).load(str(tmp_path))
    assert np.array_equal(fogged.labels, clean.labels)
    assert fogged.images.shape == clean.images.shape
    assert not np.array_equal(np.asarray(fogged.images), np.asarray(clean.images))
    assert np.array_equal(np.asarray(SyntheticSource(**world).load(str(tmp_path)).images), clean.images)


def test_with_corruption_leaves_a_clean_data_config_as_it_was() -> None:
    data = {"_target_": "x", "source": {"name": "logs"}}
    assert with_corruption(data, {"name": "none", "severity": 3}) is data
    dark = with_corruption(data, {"name": "darken", "severity": 2})
    assert dark["source"]["corruption"]["name"] == "darken" and "corruption" not in data["source"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny trained job on the built-in world (with its novelty scorer)."""
    from bayesdrive.apps.train import train
    from conftest import compose_config

    folder = tmp_path_factory.mktemp("job")
    cfg = compose_config(["debug=fast", "mc.precision=fp32", "callbacks=model_checkpoint"], folder)
    assert train(cfg)["status"] == "completed"
    return folder


@pytest.mark.slow  # trains a tiny job, evaluates it twice (about 40 s)
def test_evaluate_corrupts_the_checkpoints_own_split_and_never_reuses_a_clean_draw(
    trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import subprocess
    import sys

    from bayesdrive.apps.evaluate import draws, evaluate, write_outputs
    from conftest import compose_config

    calls: list[range] = []
    real = draws.draw_blocks
    monkeypatch.setattr(draws, "draw_blocks", lambda m, l, b, *a: calls.append(b) or real(m, l, b, *a))
    records = {}
    for job, extra in {"clean": [], "dark": ["corruption=darken", "corruption.severity=5"]}.items():
        cfg = compose_config(
            [f"ckpt={trained}", "mc.samples=4", "mc.block=2", *extra], tmp_path / job, config_name="evaluate"
        )
        records[job] = evaluate(cfg)
        write_outputs(records[job], tmp_path / job)
    clean, dark = (records[k]["checkpoints"][0] for k in ("clean", "dark"))
    assert clean["corruption"] is None and dark["corruption"]["name"] == "darken"
    assert dark["data"] is None  # still the checkpoint's own frames and split
    assert len(calls) == 2  # the corrupted draw is its own, not the clean one from the cache
    assert not np.array_equal(clean["frames"]["mean"], dark["frames"]["mean"])
    assert np.array_equal(clean["frames"]["index"], dark["frames"]["index"])
    assert np.array_equal(clean["frames"]["target"], dark["frames"]["target"])  # labels untouched
    script = Path(__file__).resolve().parents[2] / "scripts" / "corruption_table.py"
    out = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    (row,) = [line for line in out.stdout.splitlines() if line.startswith("| darken | 5 | 1 |")]
    header = out.stdout.splitlines()[0].split(" | ")
    from bayesdrive.metrics.conditions import auroc

    n = len(clean["frames"]["var"])
    expected = auroc(np.concatenate([clean["frames"]["var"], dark["frames"]["var"]]), np.arange(2 * n) >= n)
    assert f"{expected:.3f}" == row.split(" | ")[header.index("auroc_var")]
    assert any(h.startswith("flagged_") for h in header) and any(h.startswith("auroc_gmm") for h in header)
    assert (tmp_path / "corruption_table.csv").exists() and (tmp_path / "corruption_table.md").exists()


def test_the_corruptions_sweep_runs_every_family_but_glass_blur_at_every_severity_with_the_clean_frames() -> (
    None
):
    from hydra.errors import ConfigCompositionException

    from conftest import hydra_compose

    cfg = hydra_compose("+sweep=corruptions", "ckpt=RUN", config_name="evaluate")
    params = cfg.hydra.sweeper.params
    names = [n.strip() for n in str(params["corruption"]).split(",")]
    assert set(names) == {"none", *FAMILIES} - {"glass_blur"} and len(names) == len(set(names))
    assert str(params["corruption.severity"]) == "range(1,6)"
    check_renamed([f"corruption={params['corruption']}"])  # every name passes the command line's check
    with pytest.raises(ConfigCompositionException):  # an evaluate.py sweep: no retraining by mistake
        hydra_compose("+sweep=corruptions")
