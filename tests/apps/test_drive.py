"""`drive.py` jobs through the real config: episode outputs, bad input, the kappa trade-off, replay."""

import json
import math
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from bayesdrive.apps.drive import drive
from bayesdrive.control.perception import OraclePerception
from bayesdrive.control.tradeoff import AVERAGED, write_tradeoff
from bayesdrive.errors import ConfigError
from conftest import ROOT, compose_config, write_episode_record  # tests/conftest.py

SHORT = ("sim.duration_s=3", "sim.image_size=[33,100]", "output.animation_every=5")
TINY_LOG = (
    "data.source.train_drives=1",
    "data.source.val_drives=1",
    "data.source.test_drives=2",
    "data.source.frames_per_drive=20",
    "data.source.height=33",
    "data.source.width=100",
    "data.image_shape=[3,33,100]",
    "sim.image_size=[33,100]",
    "++data.source.conditions=null",
)


def run_drive(out: Path, *overrides: str) -> dict:
    return drive(compose_config(list(overrides), out, config_name="drive"))


def test_episode_writes_metrics_plot_animation_and_trace(tmp_path):
    record = run_drive(tmp_path, *SHORT, "sim.conditions=[[0,clear],[1.5,night]]", "control.kappa=1.0")
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["status"] == "completed" and saved["task"] == "episode" and saved["policy"] == "shared"
    assert saved["perception"] == "oracle" and saved["method"] is None
    assert saved["episode"]["steps"] == 60 == record["episode"]["steps"]
    assert set(saved["by_condition"]) == {"clear", "night"}
    assert (
        saved["by_condition"]["night"]["mean_share"]
        > 0.99
        > 0.01
        > saved["by_condition"]["clear"]["mean_share"]
    )
    trace = np.load(tmp_path / "trace.npz")
    assert len(trace["e"]) == 60
    assert saved["episode"]["mean_abs_offset_m"] == pytest.approx(np.abs(trace["e"]).mean())
    with Image.open(tmp_path / "animation.gif") as gif:
        assert gif.n_frames == 12 and gif.size == (300, 99 + 46)
    assert (tmp_path / "trajectory.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("control.kappa=-1", "control.kappa"),
        ("ckpt=/no/such.ckpt", "ckpt"),
        ("sim.conditions=[[0,snow]]", "sim.conditions"),
        ("human.noise_std=-1", "human.noise_std"),
        ("task=fly", "task"),
        ("control.share=cubic", "control.share"),
        ("control.uncertainty=aleatoric", "control.uncertainty"),
        ("vehicle.steering_ratio=0", "vehicle.steering_ratio must be > 0"),  # the library's checks
        ("control.feedback.zeta=-1", "control.feedback.zeta must be >= 0"),
        ("perception.oracle.correlation_s=-1", "perception.oracle.correlation_s must be >= 0"),
        ("human.reaction_s=-0.1", "human.reaction_s must be >= 0"),
        ("corruption=darken", "corruption must be none in the closed loop"),
        ("replay.shares=[0.1,2]", "replay.shares must be"),
        ("replay.deltas=[1]", "replay.deltas must be"),
    ],
)
def test_bad_input_names_the_key_and_writes_no_record(tmp_path, override, key):
    with pytest.raises(ConfigError, match=f"^{key}"):
        run_drive(tmp_path, *SHORT, override)
    assert not (tmp_path / "metrics.json").exists()


def test_kappa_sweep_gives_the_tradeoff_with_both_baselines(tmp_path):
    for i, kappa in enumerate(("0", "1.0", "inf")):
        run_drive(
            tmp_path / str(i),
            *SHORT,
            "sim.duration_s=2",
            "output.animation=false",
            "output.plot=false",
            "sim.conditions=[[0,clear],[1,night]]",
            f"control.kappa={kappa}",
        )
    rows = {r["policy"]: r for r in write_tradeoff(tmp_path)}
    assert set(rows) == {"network", "shared", "human"}
    assert rows["network"]["mean_share"] == 0.0 and rows["human"]["mean_share"] == 1.0
    assert 0.3 < rows["shared"]["mean_share"] < 1.0
    saved = json.loads((tmp_path / "tradeoff.json").read_text())["rows"]
    assert [r["policy"] for r in saved] == ["network", "shared", "human"]
    assert (tmp_path / "tradeoff.png").exists()


def test_replay_of_a_recorded_drive_scores_the_blend_per_kappa(tmp_path):
    record = run_drive(
        tmp_path,
        "task=replay",
        *TINY_LOG,
        "replay.kappas=[0,1,10,inf]",
        "perception.oracle.var.clear=1e-4",
        "human=noisy",
    )
    rows = [r for r in record["replay"] if r["target_share"] is None]  # the rows at replay.kappas
    assert [r["policy"] for r in rows] == ["network", "shared", "shared", "human"]
    arrays = np.load(tmp_path / "replay.npz")
    assert len(arrays["target"]) == record["frames"] == 40 and record["drives"] == 2
    rmse = lambda u: float(np.sqrt(np.mean((u - arrays["target"]) ** 2)))  # noqa: E731
    assert rows[0]["rmse"] == pytest.approx(rmse(arrays["mean"]))
    assert rows[-1]["rmse"] == pytest.approx(rmse(arrays["human"]))
    for row in (rows[0], rows[-1]):  # a constant share of 0 or 1 is the baseline itself
        assert row["rmse_same_effort"] == pytest.approx(row["rmse"])
    shares = [r["mean_share"] for r in rows]
    assert shares == sorted(shares) and shares[0] == 0.0 and shares[-1] == 1.0
    assert rows[1]["mean_share"] == pytest.approx(0.25, rel=0.05)  # var 1e-4 over var_unit 4e-4
    assert json.loads((tmp_path / "metrics.json").read_text())["replay"][1]["kappa"] == 1.0
    assert (tmp_path / "replay.png").exists()


@pytest.mark.slow
def test_wandb_offline_run_holds_the_episode(tmp_path, monkeypatch):
    from bayesdrive.tracking import offline_runs, read_offline_run

    monkeypatch.setenv("WANDB_MODE", "offline")
    run_drive(tmp_path, *SHORT, "logger=wandb", "sim.duration_s=1")
    (run_dir,) = offline_runs(tmp_path)
    run = read_offline_run(run_dir)
    assert run.job_type == "episode"
    assert run.summary["episode/steps"] == 20
    logged = run.logged_keys()
    assert {"animation", "plot", "episode/mean_share"} <= logged


@pytest.mark.slow
def test_cli_sweep_writes_the_tradeoff(tmp_path):
    cmd = [
        sys.executable,
        str(ROOT / "drive.py"),
        "-m",
        "control.kappa=0,inf",
        *SHORT,
        "output.animation=false",
        f"hydra.sweep.dir={tmp_path}",
    ]
    done = subprocess.run(
        cmd,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env={"OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled", "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    rows = json.loads((tmp_path / "tradeoff.json").read_text())["rows"]
    assert [r["policy"] for r in rows] == ["network", "human"]
    assert all((tmp_path / str(i) / "metrics.json").exists() for i in (0, 1))
    assert math.isclose(rows[1]["mean_share"], 1.0)


@pytest.mark.parametrize(
    ("override", "line"),
    [
        pytest.param(
            "control.kappa=-2",
            "error: control.kappa must be >= 0 (inf for human only), got -2.0",
            marks=pytest.mark.slow,
        ),
        # a constructor's check (the vehicle's, inside Hydra's instantiate) reaches the user as its one line
        ("vehicle.steering_ratio=0", "error: vehicle.steering_ratio must be > 0, got 0"),
    ],
)
def test_cli_bad_value_exits_with_one_line_error(tmp_path, override, line):
    done = subprocess.run(
        [sys.executable, str(ROOT / "drive.py"), override, f"hydra.run.dir={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=600,
        env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [line]
    assert not (tmp_path / "metrics.json").exists()


def test_frame_tags_become_schedule_condition_names():
    from bayesdrive.data.conditions import condition_names, parse_condition

    tags = {
        "road": np.array(["rural", "highway"]),
        "time": np.array(["day", "night"]),
        "weather": np.array(["clear", "fog"]),
        "shadows": np.array(["no_shadows", "shadows"]),
        "traffic": np.array(["open_road", "vehicle_ahead"]),
    }
    names = condition_names(tags, 2)
    assert names == ["clear", "highway+night+fog+shadows+vehicle_ahead"]
    assert parse_condition(names[1]).vehicle_ahead
    assert condition_names({}, 3) == ["clear"] * 3


@pytest.mark.slow
def test_trained_checkpoint_drives_and_replays(tmp_path, make_config):
    from bayesdrive.apps.train import train

    record = train(make_config("callbacks=model_checkpoint", output_dir=tmp_path / "train"))
    ckpt = record["checkpoint"]
    assert ckpt and Path(ckpt).is_file()
    world = [
        f"data.source.{k}={v}"
        for k, v in {
            "train_drives": 2,
            "val_drives": 1,
            "test_drives": 1,
            "frames_per_drive": 16,
            "frame_spacing_m": 6.0,
        }.items()
    ]
    episode = run_drive(
        tmp_path / "drive",
        f"ckpt={ckpt}",
        "sim.duration_s=0.5",
        "mc.samples=3",
        "output.animation_every=1",
    )
    assert episode["perception"] == "network" and episode["episode"]["steps"] == 10
    assert episode["method"] == record["method"] == "mc_dropout"
    assert episode["episode"]["mean_var"] > 0
    replay = run_drive(
        tmp_path / "replay",
        "task=replay",
        f"ckpt={ckpt}",
        "mc.samples=3",
        *world,
        "data.image_shape=[3,53,64]",  # the frames of the debug=tiny network
        "replay.kappas=[0,inf]",
    )
    fixed = [r["policy"] for r in replay["replay"] if r["target_share"] is None]  # the equal-share rows after
    assert replay["frames"] == 16 and fixed == ["network", "human"]
    assert replay["method"] == "mc_dropout"
    preds = np.load(tmp_path / "train" / "predictions" / "test.npz")
    arrays = np.load(tmp_path / "replay" / "replay.npz")
    np.testing.assert_allclose(np.sort(arrays["target"]), np.sort(preds["target"]), rtol=1e-6)


def test_the_tradeoff_keeps_total_and_epistemic_variance_apart(tmp_path):
    """The share rule reading the total or only the epistemic variance are two curves; the baselines,
    which read no variance, pool their seeds across the choice."""

    def episode(job: int, policy: str, kappa: float, part: str, seed: int, share: float) -> None:
        metrics = dict.fromkeys(AVERAGED, 0.0) | {"mean_share": share, "time_to_first_departure_s": None}
        record = {"task": "episode", "policy": policy, "kappa": kappa, "share": "variance"}
        record |= {"uncertainty": part, "seed": seed, "episode": metrics}
        (tmp_path / str(job)).mkdir()
        (tmp_path / str(job) / "metrics.json").write_text(json.dumps(record))

    for job, (policy, kappa, part, seed, share) in enumerate(
        [
            ("network", 0.0, "total", 0, 0.0),
            ("network", 0.0, "epistemic", 0, 0.0),
            ("shared", 1.0, "total", 0, 0.8),
            ("shared", 1.0, "total", 1, 0.6),
            ("shared", 1.0, "epistemic", 0, 0.2),
            ("shared", 1.0, "epistemic", 1, 0.1),
        ]
    ):
        episode(job, policy, kappa, part, seed, share)
    rows = {(r["policy"], r["uncertainty"]): r for r in write_tradeoff(tmp_path)}
    assert set(rows) == {("network", ""), ("shared", "epistemic"), ("shared", "total")}
    assert rows[("network", "")]["seeds"] == 1
    assert rows[("shared", "total")]["mean_share"] == pytest.approx(0.7)
    assert rows[("shared", "epistemic")]["mean_share"] == pytest.approx(0.15)


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        (("control.share=conformal",), "control.share=conformal needs conformal intervals"),
        (("control=conformal", "conformal=none"), "control.share=conformal needs conformal intervals"),
        (("control=conformal", "control.tolerance=0"), "control.tolerance must be > 0"),
        (("control=conformal", "control.tolerance=-0.01"), "control.tolerance must be > 0"),
        (("control=conformal", "control.level=0.9"), "control.level must be one of conformal.levels"),
        (("conformal=split", "control.level=0.5"), "control.level must be one of conformal.levels"),
        (("replay.tolerances=[0.01,0]",), "replay.tolerances must be"),
        (("control=conformal", "control.uncertainty=epistemic"), "control.uncertainty=epistemic"),
    ],
)
def test_bad_conformal_share_input_names_the_key(tmp_path, overrides, key):
    with pytest.raises(ConfigError, match=f"^{key}"):
        run_drive(tmp_path, *SHORT, *overrides)
    assert not (tmp_path / "metrics.json").exists()


def test_the_conformal_episode_hands_over_where_the_interval_is_wide(tmp_path):
    record = run_drive(
        tmp_path,
        *SHORT,
        "output.animation=false",
        "output.plot=false",
        "sim.conditions=[[0,clear],[1.5,night]]",
        "control=conformal",
        "human=expert",
    )
    assert (record["share"], record["tolerance"], record["level"]) == ("conformal", 0.01, 0.95)
    assert record["kappa"] is None and record["var_unit"] is None and record["policy"] == "shared"
    assert record["conformal"]["kind"] == "aci" and record["conformal"]["level"] == 0.95
    trace = np.load(tmp_path / "trace.npz")
    np.testing.assert_array_equal(trace["share"], trace["half_width"] > 0.01)
    by = record["by_condition"]
    assert by["night"]["mean_share"] == 1.0 and by["clear"]["mean_share"] == 0.0  # 2 sigma: 0.002 / 0.04
    held = np.abs(trace["u_human"] - trace["u_net"]) <= trace["half_width"]
    assert record["conformal"]["coverage"] == pytest.approx(held.mean())


def test_replay_rows_per_tolerance_sit_beside_the_kappa_rows(tmp_path):
    record = run_drive(
        tmp_path,
        "task=replay",
        *TINY_LOG,
        "replay.kappas=[0,1,inf]",
        "replay.tolerances=[0.05,0.02,0.015,0.01,0.002]",
        "conformal=split",
        "perception.oracle.var.clear=1e-4",
        "perception.oracle.correlation_s=0",
    )
    rows = [r for r in record["replay"] if r["target_share"] is None]  # at replay.kappas and .tolerances
    kappa = [r for r in rows if r["share"] == "variance"]
    conformal = [r for r in rows if r["share"] == "conformal"]
    assert [r["kappa"] for r in kappa] == [0.0, 1.0, math.inf] and len(rows) == 8
    assert [r["tolerance"] for r in conformal] == [0.05, 0.02, 0.015, 0.01, 0.002]
    assert all(set(r) >= set(kappa[0]) for r in conformal)  # the same columns, kappa null
    arrays = np.load(tmp_path / "replay.npz")
    for r in conformal:
        assert r["mean_share"] == pytest.approx(np.mean(arrays["half_width"] > r["tolerance"]))
    shares = [r["mean_share"] for r in conformal]
    assert shares == sorted(shares) and shares[0] == 0.0 and shares[-1] == 1.0
    # split conformal on the oracle's own draws: its 95% half-width is about 1.96 sigma = 0.0196 1/m
    assert record["conformal"]["mean_half_width"] == pytest.approx(0.0196, rel=0.1)
    assert (tmp_path / "replay.png").exists()


def test_the_tradeoff_keeps_the_conformal_rule_apart_at_equal_share(tmp_path):
    variance = {"share": "variance", "tolerance": None, "level": None}

    def tolerance(t: float) -> dict:
        rule = {"share": "conformal", "kappa": None, "tolerance": t, "level": 0.95}
        return rule | {"conformal": {"kind": "aci"}}

    jobs = [
        ("network", variance | {"kappa": 0.0}, 0, 0.0),
        ("shared", variance | {"kappa": 1.0}, 0, 0.5),
        ("shared", tolerance(0.01), 0, 0.4),
        ("shared", tolerance(0.01), 1, 0.6),
        ("shared", tolerance(0.002), 0, 0.9),
        ("network", tolerance(math.inf), 0, 0.0),
    ]
    for job, (policy, rule, seed, share) in enumerate(jobs):
        write_episode_record(tmp_path, job, policy, rule, seed, share)
    rows = write_tradeoff(tmp_path)
    assert [(r["policy"], r["share"], r["kappa"], r["tolerance"]) for r in rows] == [
        ("network", "", 0.0, None),
        ("shared", "variance", 1.0, None),
        ("shared", "conformal", None, 0.01),
        ("shared", "conformal", None, 0.002),
    ]
    assert rows[0]["seeds"] == 1 and rows[2]["seeds"] == 2
    assert rows[2]["mean_share"] == pytest.approx(0.5) and rows[2]["tracker"] == "aci"
    from bayesdrive.control.plots import _rule_curves

    curves = _rule_curves([r for r in rows if r["policy"] == "shared"])
    assert {knob: len(line) for (_, knob), line in curves.items()} == {"kappa": 1, "tolerance": 2}
    assert (tmp_path / "tradeoff.png").exists()


@pytest.fixture
def small_checkpoint(checkpoint):
    """A small untrained network's checkpoint with (or without) the final validation predictions that
    calibrate conformal intervals."""

    def make(calibrated: bool) -> Path:
        rng = np.random.default_rng(0)
        target = rng.normal(0, 0.02, 300)
        frames = {"target": target, "mean": np.zeros(300), "var": np.full(300, 4e-4)}
        frames |= {"time_s": np.tile(np.arange(100) * 0.05, 3), "drive": np.repeat(["a", "b", "c"], 100)}
        return checkpoint(calibration=frames if calibrated else None, name=f"model_{calibrated}.ckpt")

    return make


def test_the_network_calibrates_on_the_checkpoints_validation_frames(tmp_path, small_checkpoint):
    drive_args = ("sim.duration_s=0.5", "mc.samples=2", "output.animation=false", "output.plot=false")
    drive_args += ("control=conformal",)
    record = run_drive(tmp_path / "drive", f"ckpt={small_checkpoint(True)}", *drive_args)
    assert record["perception"] == "network" and record["share"] == "conformal"
    trace = np.load(tmp_path / "drive" / "trace.npz")
    assert np.all(np.isfinite(trace["half_width"])) and np.all(trace["half_width"] > 0)
    np.testing.assert_array_equal(trace["share"], trace["half_width"] > 0.01)
    old = small_checkpoint(False)
    with pytest.raises(ConfigError, match=f"^ckpt: {old} holds no validation predictions"):
        run_drive(tmp_path / "old", f"ckpt={old}", *drive_args)


@dataclass
class FixedNovelty(OraclePerception):
    """The oracle, with a scorer of one kind whose p-values are `p`, handed out in replay order."""

    p: list[float] = field(default_factory=list)
    novelty_kinds: list[str] = field(default_factory=lambda: ["gmm", "gmm_conditions"])

    def novelty(self, frames: np.ndarray, score: str) -> np.ndarray:
        out, self.p = self.p[: len(frames)], self.p[len(frames) :]
        return np.array(out)


def _replay_with(tmp_path: Path, perception: OraclePerception, *overrides: str) -> dict:
    """replay_job as drive.py runs it, with `perception` in place of the one `ckpt` would build."""
    from bayesdrive.apps.drive import build_intervals, build_rule
    from bayesdrive.apps.replay import replay_job
    from bayesdrive.control.humans import build_human

    cfg = compose_config(
        ["task=replay", *TINY_LOG, "perception.oracle.correlation_s=0", *overrides], tmp_path, "drive"
    )
    rule = build_rule(cfg, perception)
    return replay_job(
        cfg, perception, (33, 100), rule, build_human(cfg.human), 0.0, build_intervals(cfg, perception)
    )


def test_the_replay_runs_novelty_conformal_and_either_at_equal_share(tmp_path):
    p = [0.5] * 20 + [0.5] * 10 + [0.01] * 10  # the second test drive's last half reads unfamiliar
    perception = FixedNovelty(var={"clear": 1e-4}, p=p)
    record = _replay_with(
        tmp_path, perception, "control=either", "replay.kappas=[0,inf]", "replay.tolerances=[0.02,0.01]",
        "replay.deltas=[0.01,0.05]", "replay.shares=[0.1,0.3]",
    )  # fmt: skip
    assert (record["share"], record["delta"], record["score"], record["tolerance"]) == (
        "either",
        0.05,
        "gmm_conditions",
        0.01,
    )
    rows = record["replay"]
    fixed = [
        (r["share"], r["kappa"] or r["delta"], r["tolerance"]) for r in rows if r["target_share"] is None
    ]
    assert fixed == [
        ("variance", None, None),  # kappa 0: `or` reads it as None
        ("variance", math.inf, None),
        ("conformal", None, 0.02),
        ("conformal", None, 0.01),
        ("novelty", 0.01, None),
        ("novelty", 0.05, None),
        ("either", 0.05, 0.02),
        ("either", 0.05, 0.01),
    ]
    arrays = np.load(tmp_path / "replay.npz")
    np.testing.assert_array_equal(arrays["novelty_p"], p)
    assert arrays["s"].shape == (len(rows), 40) and not arrays["corrupted"].any()
    for r, s in zip(rows, arrays["s"], strict=True):
        assert r["mean_share"] == pytest.approx(s.mean()) and r["latency_s"] is r["share_in"] is None
        if r["share"] == "novelty":
            np.testing.assert_array_equal(s, np.array(p) <= r["delta"])
        if r["share"] == "either":
            expected = (np.array(p) <= r["delta"]) | (arrays["half_width"] > r["tolerance"])
            np.testing.assert_array_equal(s, expected)
    matched = {(r["target_share"], r["share"]): r for r in rows if r["target_share"] is not None}
    assert {share for _, share in matched} == {"variance", "conformal", "novelty", "either"}
    for q in (0.1, 0.3):
        assert matched[(q, "variance")]["mean_share"] == pytest.approx(q, abs=0.002)
        assert matched[(q, "conformal")]["mean_share"] == q  # distinct half-widths: exactly q * 40 frames
        assert matched[(q, "either")]["mean_share"] <= q
    # ties: ten p-values of 0.01 are all flagged or none, so novelty reaches 0.25 at most
    assert matched[(0.1, "novelty")]["mean_share"] == 0.0 and matched[(0.3, "novelty")]["mean_share"] == 0.25
    assert matched[(0.3, "novelty")]["delta"] == 0.01


def test_the_replay_reads_the_corruption_window_and_times_the_hand_over(tmp_path):
    perception = FixedNovelty(var={"clear": 1e-4}, p=[0.5] * 40)
    record = _replay_with(
        tmp_path, perception, "control=novelty", "replay.kappas=[0,inf]", "replay.shares=[]",
        "corruption=darken", "corruption.severity=2", "corruption.start_s=1.0", "corruption.end_s=2.0",
    )  # fmt: skip
    arrays = np.load(tmp_path / "replay.npz")
    stretch = record["corruption"]["stretches"]
    assert len(stretch) == 2 and record["corruption"]["frames"] == int(arrays["corrupted"].sum()) > 0
    assert all(1.0 <= start <= end < 2.0 for _, start, end in stretch)
    rows = {(r["share"], r["policy"]): r for r in record["replay"]}
    assert rows[("variance", "human")]["latency_s"] == 0.0  # human only: handed over from the first frame
    network = rows[("variance", "network")]
    assert network["latency_s"] is None and network["missed"] == 2 and network["share_in"] == 0.0


def test_a_novelty_score_the_checkpoint_lacks_is_one_line_naming_the_key(tmp_path, checkpoint):
    with pytest.raises(
        ConfigError, match=r"^control.score=gmm_conditions: must be a novelty score; the checkpoint holds no"
    ):
        run_drive(tmp_path, *SHORT, f"ckpt={checkpoint()}", "control=novelty", "mc.samples=2")
    with pytest.raises(
        ConfigError,
        match=r"^control.score=mahal: must be one of the checkpoint's novelty scores \(gmm, gmm_conditions\)",
    ):
        _replay_with(tmp_path, FixedNovelty(), "control=either", "control.score=mahal")
    assert not (tmp_path / "metrics.json").exists()
    with pytest.raises(ConfigError, match="^control.share must be a network's rule"):
        run_drive(tmp_path, *SHORT, "control=either")  # the oracle has no features
