"""Shared control on recorded drives: the network predicts each logged frame, a simulated human tracks the
logged command, and the blend is scored against the logged command for every kappa.

Open loop: the car's path is the recorded one, so this measures the command the blend would have given,
not where the car would have gone. The human's ideal command is the recorded one (they drove the log);
delay, noise and lapses make it human. Any data source of `data=` works (its split `replay.split`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from omegaconf import DictConfig

from bayesdrive.config import ConfigError
from bayesdrive.control.blend import ShareRule
from bayesdrive.control.humans import SimulatedHuman
from bayesdrive.control.metrics import count_runs
from bayesdrive.control.perception import Perception
from bayesdrive.control.plots import replay_plot
from bayesdrive.data.frames import FrameSet
from bayesdrive.records import atomic_write_json, job_record
from bayesdrive.seeding import derived_seed
from bayesdrive.tracking.jobs import log_job


def drive_order(frames: FrameSet, split: str) -> list[np.ndarray]:
    """Frame indices of each drive of `split`, in time order."""
    idx = frames.indices(split)
    if not len(idx):
        raise ConfigError(f"replay.split {split!r} has no frames in this data source")
    return [
        d[np.argsort(frames.time_s[d], kind="stable")]
        for d in (idx[frames.drive[idx] == k] for k in np.unique(frames.drive[idx]))
    ]


def condition_names(tags: dict[str, np.ndarray], n: int) -> list[str]:
    """Per frame, its condition tags as a name of the closed-loop schedule (`night+fog`, `clear`)."""
    plain = {"rural", "day", "clear", "no_shadows", "open_road", ""}
    keys = [k for k in ("road", "time", "weather", "shadows", "traffic") if k in tags]
    return [
        "+".join(str(tags[k][i]) for k in keys if str(tags[k][i]) not in plain) or "clear" for i in range(n)
    ]


def _dt(times: np.ndarray, hz: float | None) -> float:
    if hz:
        return 1.0 / float(hz)
    steps = np.diff(times)
    return float(np.median(steps)) if len(steps) and np.median(steps) > 0 else 0.05


def replay_rows(
    target: np.ndarray,
    mean: np.ndarray,
    var: np.ndarray,
    human: np.ndarray,
    kappas: list[float],
    mode: str,
    var_unit: float,
    threshold: float,
    min_steps: int,
) -> list[dict[str, Any]]:
    """Per kappa: RMSE/MAE of the blended command against the recorded one, mean share, interventions.

    `rmse_same_effort` blends with the constant share mean(s) instead: where the variance tells which frames
    to hand over, `rmse` is below it; where it does not, the uncertainty bought nothing over a fixed split.
    """
    rows = []
    for kappa in kappas:
        rule = ShareRule(kappa=float(kappa), mode=mode, var_unit=var_unit)
        u, s = rule.blend(mean, human, var)
        fixed = (1.0 - s.mean()) * mean + s.mean() * human
        rows.append(
            {
                "kappa": rule.kappa,
                "policy": rule.policy,
                "rmse": float(np.sqrt(np.mean((u - target) ** 2))),
                "mae": float(np.mean(np.abs(u - target))),
                "mean_share": float(np.mean(s)),
                "rmse_same_effort": float(np.sqrt(np.mean((fixed - target) ** 2))),
                "interventions": count_runs(s > threshold, min_steps)[0],
            }
        )
    return rows


def replay_job(
    cfg: DictConfig,
    perception: Perception,
    size: tuple[int, int],
    rule: ShareRule,
    human: SimulatedHuman,
    started: float,
) -> dict[str, Any]:
    """Every kappa of `replay.kappas` on the recorded drives of `data`, with `rule`'s share mode and unit."""
    out = Path(cfg.paths.output_dir)
    unit = rule.var_unit
    datamodule = hydra.utils.instantiate(cfg.data)
    datamodule.setup()
    frames: FrameSet = datamodule.frames
    if frames.frames.shape[1:3] != size:
        raise ConfigError(
            f"data gives {frames.frames.shape[1]}x{frames.frames.shape[2]} frames, the network "
            f"takes {size[0]}x{size[1]}"
        )
    names_all = condition_names(frames.tags, len(frames.labels))
    parts: dict[str, list[np.ndarray]] = {"target": [], "mean": [], "var": [], "human": []}
    for n, idx in enumerate(drive_order(frames, str(cfg.replay.split))):
        dt = _dt(frames.time_s[idx], cfg.replay.hz)
        target = np.asarray(frames.labels[idx], dtype=np.float64)
        perception.reset(derived_seed(int(cfg.seed), "replay", n), dt)
        mean, var = perception.predict(np.asarray(frames.frames[idx]), target, [names_all[i] for i in idx])
        parts["target"].append(target)
        parts["mean"].append(mean)
        parts["var"].append(var)
        parts["human"].append(human.track(target, dt, derived_seed(int(cfg.seed), "replay-human", n))[0])
    target, mean, var, u_human = (np.concatenate(parts[k]) for k in ("target", "mean", "var", "human"))
    kappas = [float(k) for k in cfg.replay.kappas]
    rows = replay_rows(
        target,
        mean,
        var,
        u_human,
        kappas,
        rule.mode,
        unit,
        float(cfg.control.intervention.threshold),
        int(cfg.control.intervention.steps),
    )
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "replay.npz", target=target, mean=mean, var=var, human=u_human)
    replay_plot(out / "replay.png", rows)
    record = job_record(
        cfg,
        "completed",
        task="replay",
        share=rule.mode,
        var_unit=unit,
        human=human.name,
        perception="oracle" if cfg.ckpt is None else "network",
        split=str(cfg.replay.split),
        frames=int(len(target)),
        drives=len(parts["target"]),
        replay=rows,
        files={"arrays": "replay.npz", "plot": "replay.png"},
        runtime_s=round(time.time() - started, 2),
    )
    log_job(cfg, record, out)
    atomic_write_json(out / "metrics.json", record)
    for r in rows:
        kappa = "inf" if math.isinf(r["kappa"]) else f"{r['kappa']:g}"
        print(
            f"kappa={kappa:>6s} {r['policy']:7s} rmse {r['rmse']:.5f}  mae {r['mae']:.5f}  "
            f"mean s {r['mean_share']:.3f}  rmse at the same constant s {r['rmse_same_effort']:.5f}  "
            f"interventions {r['interventions']}"
        )
    return record
