"""`drive.py task=replay`: shared control on recorded drives. The network predicts each logged frame, a
simulated human tracks the logged command, and the blend is scored against the logged command for every
kappa.

With `conformal=<kind>` the network's prediction also has an online conformal interval, labelled by the
logged curvature (what the person steered) and run along the drives in time order, and every tolerance of
`replay.tolerances` gives a row of the conformal rule (s = 1 where the half-width exceeds it) beside the
kappa rows: the two rules read at equal mean share.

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

from bayesdrive import stopping
from bayesdrive.control.blend import ConformalShare, NoveltyShare, ShareRule, variance_unit
from bayesdrive.control.humans import SimulatedHuman
from bayesdrive.control.intervals import FrameIntervals
from bayesdrive.control.perception import Perception
from bayesdrive.control.plots import replay_plot
from bayesdrive.control.recorded import drive_order, frame_dt, kappa_rows, tolerance_rows, track_drives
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
    rule: ShareRule | ConformalShare | NoveltyShare,
    human: SimulatedHuman,
    started: float,
    intervals: FrameIntervals | None = None,
) -> dict[str, Any]:
    """Every kappa of `replay.kappas` on the recorded drives of `data`, with `rule`'s share mode and unit
    (the paper's variance rule where `rule` is the conformal one), and with `intervals` every tolerance of
    `replay.tolerances`."""
    if isinstance(rule, NoveltyShare):
        raise ConfigError(
            "control.share=novelty drives the closed loop (task=episode); on recorded frames, evaluate.py "
            "reports each novelty score's hand-over rate (`novelty.alarms`)"
        )
    out = Path(cfg.paths.output_dir)
    conformal = isinstance(rule, ConformalShare)
    unit = variance_unit(cfg.control.var_unit, perception.label_scale) if conformal else rule.var_unit
    mode = "variance" if conformal else rule.mode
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
    with stopping.phase("replay"):  # the MC chunks inside each drive's prediction are its safe points
        for n, idx in enumerate(order):
            target = np.asarray(frames.labels[idx], dtype=np.float64)
            dt = frame_dt(frames.time_s[idx], cfg.replay.hz)
            perception.reset(derived_seed(int(cfg.seed), "replay", n), dt)
            names = [names_all[i] for i in idx]
            mean, var = perception.predict(np.asarray(frames.images[idx]), target, names)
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
    rows = [
        {"share": mode} | row
        for row in kappa_rows(
            target, mean, var, u_human, kappas, var_unit=unit, mode=mode, intervention=intervention
        )
    ]
    arrays = {"target": target, "mean": mean, "var": var, "human": u_human}
    extra: dict[str, Any] = {}
    if intervals is not None:  # the drives in the order `drive_order` gives them, each in time order
        half_width, held = intervals.sequence(target, mean, var)
        tolerances = [float(t) for t in cfg.replay.tolerances]
        rows += tolerance_rows(
            target, mean, half_width, u_human, tolerances, level=intervals.level, intervention=intervention
        )
        arrays |= {"half_width": half_width, "held": held}
        extra["conformal"] = intervals.summary(held, half_width)
    if conformal:
        extra |= {"tolerance": rule.tolerance, "level": rule.level}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "replay.npz", lambda f: np.savez(f, **arrays))
    replay_plot(out / "replay.png", rows)
    record = job_record(
        cfg,
        "completed",
        task="replay",
        share=rule.mode,
        var_unit=unit,
        **extra,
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
        if r["share"] == "conformal":
            name = f"tolerance={r['tolerance']:g}"
        else:
            name = "kappa=" + ("inf" if math.isinf(r["kappa"]) else f"{r['kappa']:g}")
        print(
            f"{name:>16s} {r['policy']:7s} rmse {r['rmse']:.5f}  mae {r['mae']:.5f}  "
            f"mean s {r['mean_share']:.3f}  rmse at the same constant s {r['rmse_same_effort']:.5f}  "
            f"interventions {r['interventions']}"
        )
    return record
