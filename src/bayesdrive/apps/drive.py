"""One `drive.py` job: a closed-loop episode (`task=episode`) or a recorded-drive replay (`task=replay`).

An episode writes `metrics.json` (the common record plus `episode`, `by_condition`), `trace.npz` (every
step), `trajectory.png` and `animation.gif`; a replay writes `metrics.json` with `replay` rows per kappa
(and per tolerance of the conformal rule) and `replay.png`. `ckpt=null` drives with the oracle perception
(see perception.py), so a fresh clone runs without training. With `conformal=<kind>` the network's command
has online conformal intervals, calibrated on the perception's validation frames; `control=conformal`
hands over on their width.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from bayesdrive import stopping
from bayesdrive.apps.replay import replay_job
from bayesdrive.config import validate_drive
from bayesdrive.conformal.online import ConformalConfig
from bayesdrive.control.blend import (
    CONFORMAL,
    EITHER,
    NOVELTY,
    SHARE_RULES,
    Blend,
    ConformalShare,
    EitherShare,
    NoveltyShare,
    ShareRule,
    variance_unit,
)
from bayesdrive.control.humans import LaneFeedback, SimulatedHuman, build_human
from bayesdrive.control.intervals import FrameIntervals, covered
from bayesdrive.control.metrics import by_condition, episode_metrics
from bayesdrive.control.perception import NetworkPerception, OraclePerception, Perception, check_score
from bayesdrive.control.plots import animation, trajectory_plot
from bayesdrive.control.simulator import Episode, Schedule
from bayesdrive.control.world import Bicycle, CarCamera, Road
from bayesdrive.errors import ConfigError, check, unwrapped_input_errors
from bayesdrive.mc.sampling import SamplerConfig
from bayesdrive.records import atomic_write, atomic_write_json, job_record
from bayesdrive.seeding import derived_seed
from bayesdrive.tracking.jobs import log_job

log = logging.getLogger(__name__)


def build_perception(cfg: DictConfig) -> tuple[Perception, tuple[int, int]]:
    """The network of `ckpt` (and its frame size), or the oracle for `ckpt=null`."""
    if cfg.ckpt is None:
        oracle = OraclePerception(
            var=dict(cfg.perception.oracle.var),
            correlation_s=float(cfg.perception.oracle.correlation_s),
            label_scale=float(cfg.perception.oracle.label_scale),
        )
        return oracle, tuple(int(v) for v in cfg.sim.image_size)  # type: ignore[return-value]
    from bayesdrive.models.checkpoints import checkpoint_config, load_module

    path = Path(str(cfg.ckpt))
    if not path.is_file():
        raise ConfigError(f"ckpt: no checkpoint file at {path} (ckpt=null drives with the oracle perception)")
    data = checkpoint_config(path)["data"]
    shape, color = data["image_shape"], str(data.get("color", "rgb"))
    mc: SamplerConfig = OmegaConf.to_object(cfg.mc)  # type: ignore[assignment]
    module = load_module(path)
    perception = NetworkPerception(
        module.predictor_with(mc),
        mc.samples,
        color=color,
        uncertainty=str(cfg.control.uncertainty),
        calibration=module.calibration,
    )
    return perception, (int(shape[1]), int(shape[2]))


def build_rule(cfg: DictConfig, perception: Perception) -> Blend:
    """The share rule of `control`; a novelty score is checked against the checkpoint scorer's kinds."""
    c = cfg.control
    check(c.share in SHARE_RULES, "control.share", f"one of {', '.join(SHARE_RULES)}", c.share)
    conformal = ConformalShare(tolerance=float(c.tolerance), level=float(c.level))
    if c.share in (NOVELTY, EITHER):
        check_score(str(c.score), perception.novelty_kinds)
        novelty = NoveltyShare(delta=float(c.delta), score=str(c.score))
        return novelty if c.share == NOVELTY else EitherShare(novelty, conformal)
    if c.share == CONFORMAL:
        return conformal
    unit = variance_unit(c.var_unit, perception.label_scale)
    return ShareRule(kappa=float(c.kappa), mode=str(c.share), var_unit=unit)


def build_intervals(cfg: DictConfig, perception: Perception) -> FrameIntervals | None:
    """The conformal intervals of `conformal=<kind>` at `control.level`, calibrated on the perception's
    validation frames (the oracle's: draws of its own error in clear weather); None for `conformal=none`."""
    settings: ConformalConfig = OmegaConf.to_object(cfg.conformal)  # type: ignore[assignment]
    if settings.kind == "none":
        return None
    calibration = perception.calibration(derived_seed(int(cfg.seed), "oracle-calibration"), 1.0 / cfg.sim.hz)
    if calibration is None:
        raise ConfigError(
            f"ckpt: {cfg.ckpt} holds no validation predictions to calibrate conformal.kind={settings.kind} "
            "on (train.py stores them in the checkpoints it writes)"
        )
    return FrameIntervals(settings, calibration, float(cfg.control.level))


@unwrapped_input_errors()
def drive(cfg: DictConfig) -> dict[str, Any]:
    """Run the job described by `cfg`; returns the record written to `metrics.json` (`interrupted` when
    told to stop: bayesdrive.stopping)."""
    validate_drive(cfg)
    started = time.time()
    with stopping.recording(cfg, Path(cfg.paths.output_dir) / "metrics.json", "drive.py"):
        perception, size = build_perception(cfg)
        rule = build_rule(cfg, perception)
        intervals = build_intervals(cfg, perception)
        job = replay_job if cfg.task == "replay" else episode_job
        return job(cfg, perception, size, rule, build_human(cfg.human), started, intervals)


def episode_job(
    cfg: DictConfig,
    perception: Perception,
    size: tuple[int, int],
    rule: Blend,
    human: SimulatedHuman,
    started: float,
    intervals: FrameIntervals | None = None,
) -> dict[str, Any]:
    """A closed-loop episode on a generated road; `size` is the camera frame (H, W) the perception takes."""
    out = Path(cfg.paths.output_dir)
    sim = cfg.sim
    vehicle = hydra.utils.instantiate(cfg.vehicle)
    road = Road.generate(sim.speed_mps * sim.duration_s * 1.2 + 300.0, int(sim.road_seed))
    episode = Episode(
        road=road,
        bicycle=Bicycle(vehicle, float(sim.speed_mps), float(sim.max_wheel_rate_deg_s)),
        camera=CarCamera(size=size, half_width_m=float(sim.half_width_m)),
        perception=perception,
        human=human,
        rule=rule,
        feedback=LaneFeedback(**cfg.control.feedback),
        net_feedback=bool(cfg.control.net_feedback),
        hz=float(sim.hz),
        duration_s=float(sim.duration_s),
        abort_m=float(sim.abort_m),
        schedule=Schedule(OmegaConf.to_container(sim.conditions)),  # type: ignore[arg-type]
        intervals=intervals,
    )
    every = int(cfg.output.animation_every) if cfg.output.animation else 0
    with stopping.phase("drive episode"):
        trace, frames = episode.run(int(cfg.seed), keep_every=every)
    inter = cfg.control.intervention
    metrics = episode_metrics(
        trace, float(sim.hz), float(sim.departure_m), float(inter.threshold), int(inter.steps)
    )
    planned = int(round(sim.duration_s * sim.hz))
    status = "completed" if metrics["steps"] == planned else "aborted"
    files = {"trace": "trace.npz"}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "trace.npz", lambda f: np.savez(f, **trace))
    if cfg.output.plot:
        trajectory_plot(out / "trajectory.png", road, trace, float(sim.half_width_m), float(sim.departure_m))
        files["plot"] = "trajectory.png"
    if frames:
        animation(out / "animation.gif", frames, trace, every, float(sim.hz), int(cfg.output.animation_scale))
        files["animation"] = "animation.gif"
    record = job_record(
        cfg,
        status,
        task="episode",
        policy=rule.policy,
        **rule_fields(rule),
        uncertainty=str(cfg.control.uncertainty),
        perception="oracle" if cfg.ckpt is None else "network",
        method=perception.method,
        human=episode.human.name,
        episode=metrics,
        by_condition=by_condition(trace),
        **({} if intervals is None else {"conformal": episode_intervals(intervals, trace)}),
        files=files,
        runtime_s=round(time.time() - started, 2),
    )
    log_job(cfg, record, out)
    atomic_write_json(out / "metrics.json", record)
    _print(record)
    return record


def rule_fields(rule: Blend) -> dict[str, Any]:
    """What names the share rule in a record: kappa and var_unit, the conformal tolerance and level,
    the novelty delta and score, or both of either (the others null), so the trade-off groups them apart."""
    names = {"kappa": None, "share": rule.mode, "var_unit": None, "tolerance": None, "level": None}
    return names | rule.fields()


def episode_intervals(intervals: FrameIntervals, trace: dict[str, np.ndarray]) -> dict[str, Any]:
    """The tracker and how often the human's command fell inside the network command's interval."""
    held = covered(trace["u_human"], trace["u_net"], trace["half_width"])
    return intervals.summary(held, trace["half_width"])


def rule_name(record: dict[str, Any]) -> str:
    if record["share"] == CONFORMAL:
        return f"conformal tolerance={record['tolerance']:g} level={record['level']:g}"
    if record["share"] == NOVELTY:
        return f"novelty {record['score']} delta={record['delta']:g}"
    if record["share"] == EITHER:
        novelty = f"novelty {record['score']} delta={record['delta']:g}"
        return f"either {novelty} or conformal tolerance={record['tolerance']:g} level={record['level']:g}"
    return f"kappa={record['kappa']:g}" if record["kappa"] is not None else "kappa=inf"


def _print(record: dict[str, Any]) -> None:
    ep = record["episode"]
    print(
        f"{record['policy']} {rule_name(record)} ({record['status']}): "
        f"{ep['distance_km'] * 1000:.0f} m, mean |e| {ep['mean_abs_offset_m']:.3f} m, "
        f"{ep['departures']} departures, mean s {ep['mean_share']:.3f}, "
        f"{ep['interventions']} interventions, "
        f"autonomy {ep['autonomy']:.3f}"
    )
    for name, row in record["by_condition"].items():
        print(
            f"  {name:6s} mean s {row['mean_share']:.3f}  mean var {row['mean_var']:.2e}  "
            f"mean |e| {row['mean_abs_offset_m']:.3f} m"
        )
