"""`drive.py task=replay`: shared control on recorded drives. The network predicts each logged frame, a
simulated human tracks the logged command, and the blend is scored against the logged command for every
kappa.

Open loop: the car's path is the recorded one, so this measures the command the blend would have given,
not where the car would have gone. The human's ideal command is the recorded one (they drove the log);
delay, noise and lapses make it human. Any data source of `data=` works (its split `replay.split`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from bayesdrive.control.blend import ShareRule
from bayesdrive.control.humans import SimulatedHuman
from bayesdrive.control.perception import Perception
from bayesdrive.control.plots import replay_plot
from bayesdrive.control.recorded import drive_order, frame_dt, kappa_rows, track_drives
from bayesdrive.data.conditions import condition_names
from bayesdrive.data.datamodule import build_datamodule
from bayesdrive.data.frames import FrameSet
from bayesdrive.errors import ConfigError
from bayesdrive.records import atomic_write, atomic_write_json, job_record
from bayesdrive.seeding import derived_seed
from bayesdrive.tracking.jobs import log_job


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
    datamodule = build_datamodule(cfg.data)
    datamodule.setup()
    frames: FrameSet = datamodule.frames
    if frames.images.shape[1:3] != size:
        raise ConfigError(
            f"data gives {frames.images.shape[1]}x{frames.images.shape[2]} frames, the network "
            f"takes {size[0]}x{size[1]}"
        )
    names_all = condition_names(frames.tags, len(frames.labels))
    parts: dict[str, list[np.ndarray]] = {"target": [], "mean": [], "var": []}
    order = drive_order(frames, str(cfg.replay.split))
    for n, idx in enumerate(order):
        target = np.asarray(frames.labels[idx], dtype=np.float64)
        dt = frame_dt(frames.time_s[idx], cfg.replay.hz)
        perception.reset(derived_seed(int(cfg.seed), "replay", n), dt)
        mean, var = perception.predict(np.asarray(frames.images[idx]), target, [names_all[i] for i in idx])
        parts["target"].append(target)
        parts["mean"].append(mean)
        parts["var"].append(var)
    target, mean, var = (np.concatenate(parts[k]) for k in ("target", "mean", "var"))
    ends = np.cumsum([len(idx) for idx in order])
    u_human = track_drives(
        human,
        target,
        [np.arange(end - len(idx), end) for idx, end in zip(order, ends, strict=True)],
        np.concatenate([frames.time_s[idx] for idx in order]),
        lambda n, _: derived_seed(int(cfg.seed), "replay-human", n),
        cfg.replay.hz,
    )
    kappas = [float(k) for k in cfg.replay.kappas]
    inter = cfg.control.intervention
    intervention = (float(inter.threshold), int(inter.steps))
    rows = kappa_rows(
        target, mean, var, u_human, kappas, var_unit=unit, mode=rule.mode, intervention=intervention
    )
    out.mkdir(parents=True, exist_ok=True)
    arrays = {"target": target, "mean": mean, "var": var, "human": u_human}
    atomic_write(out / "replay.npz", lambda f: np.savez(f, **arrays))
    replay_plot(out / "replay.png", rows)
    record = job_record(
        cfg,
        "completed",
        task="replay",
        share=rule.mode,
        var_unit=unit,
        human=human.name,
        perception="oracle" if cfg.ckpt is None else "network",
        method=perception.method,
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
