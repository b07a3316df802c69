"""`drive.py task=replay`: shared control on recorded drives. The network predicts each logged frame, a
simulated human tracks the logged command, and the blend is scored against the logged command per rule.

Rows: the paper's rule per kappa of `replay.kappas`; with `conformal=<kind>` (an online conformal
interval of the network's command, labelled by the logged curvature, run along the drives in time order)
the conformal rule per tolerance of `replay.tolerances`; with `control=novelty|either` (the frames'
novelty p-values of `control.score`) the novelty rule per delta of `replay.deltas`, and with both
readings the either rule per tolerance at `control.delta`. Then every rule the replay reads is set to each
mean share of `replay.shares` (`equal_share_rules`), so the rules compare at equal human effort. Where the
data marks corrupted frames (`corrupted_frames`), each row says how fast the rule handed over once a
corrupted stretch began and its share inside and outside the stretches.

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
from omegaconf import DictConfig, OmegaConf

from bayesdrive import stopping
from bayesdrive.control.blend import (
    Blend,
    ConformalShare,
    EitherShare,
    NoveltyShare,
    ShareRule,
    variance_unit,
)
from bayesdrive.control.humans import SimulatedHuman
from bayesdrive.control.intervals import FrameIntervals
from bayesdrive.control.perception import Perception
from bayesdrive.control.plots import replay_plot
from bayesdrive.control.recorded import (
    Stretches,
    corrupted_frames,
    drive_order,
    equal_share_rules,
    frame_dt,
    rule_rows,
    track_drives,
)
from bayesdrive.data.conditions import condition_names
from bayesdrive.data.corruptions import with_corruption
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
    rule: Blend,
    human: SimulatedHuman,
    started: float,
    intervals: FrameIntervals | None = None,
) -> dict[str, Any]:
    """Every row of the module docstring on the recorded drives of `data`; the kappa rows read `rule`'s
    share mode and unit where it is a kappa rule, else the paper's variance rule."""
    out = Path(cfg.paths.output_dir)
    if isinstance(rule, ShareRule):
        mode, unit = rule.mode, rule.var_unit
    else:
        mode, unit = "variance", variance_unit(cfg.control.var_unit, perception.label_scale)
    frames, data = _frames(cfg, size)
    order = drive_order(frames, str(cfg.replay.split))
    score = str(cfg.control.score) if "novelty_p" in rule.reads else None
    arrays = _predict(cfg, perception, frames, order, score, corrupted_frames(frames, data.get("source")))
    ends = np.cumsum([len(idx) for idx in order])
    drives = [np.arange(end - len(idx), end) for idx, end in zip(order, ends, strict=True)]
    arrays["human"] = track_drives(
        human,
        arrays["target"],
        drives,
        arrays["time_s"],
        lambda n, _: derived_seed(int(cfg.seed), "replay-human", n),
        cfg.replay.hz,
    )
    values = {"var": arrays["var"]}
    extra: dict[str, Any] = {k: v for k, v in rule.fields().items() if k not in ("kappa", "var_unit")}
    if intervals is not None:  # the drives in the order `drive_order` gives them, each in time order
        sequence = intervals.sequence(arrays["target"], arrays["mean"], arrays["var"])
        arrays["half_width"], arrays["held"] = sequence
        values["half_width"] = arrays["half_width"]
        extra["conformal"] = intervals.summary(arrays["held"], arrays["half_width"])
    if score is not None:
        values["novelty_p"] = arrays["novelty_p"]
    stretches = Stretches.of(arrays["corrupted"], arrays["time_s"], drives)
    level = intervals.level if intervals is not None else float(cfg.control.level)
    rows, shares = _rows(cfg, arrays, values, stretches, mode=mode, unit=unit, level=level, score=score)
    arrays["s"] = np.asarray(shares, dtype=np.float32)  # (rows, frames): each row's s, as metrics.json orders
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
        frames=int(len(arrays["target"])),
        drives=len(order),
        corruption=_corruption(stretches, order, frames),
        replay=rows,
        files={"arrays": "replay.npz", "plot": "replay.png"},
        runtime_s=round(time.time() - started, 2),
    )
    log_job(cfg, record, out)
    atomic_write_json(out / "metrics.json", record)
    for r in rows:
        _print(r)
    return record


def _frames(cfg: DictConfig, size: tuple[int, int]) -> tuple[FrameSet, dict[str, Any]]:
    """The log's frames as the camera shows them under `corruption`, and the data config they came from."""
    data = with_corruption(OmegaConf.to_container(cfg.data, resolve=True), cfg.corruption)  # type: ignore[arg-type]
    datamodule = build_datamodule(data)
    datamodule.setup()
    frames: FrameSet = datamodule.frames
    if frames.images.shape[1:3] != size:
        raise ConfigError(
            f"data gives {frames.images.shape[1]}x{frames.images.shape[2]} frames, the network "
            f"takes {size[0]}x{size[1]}"
        )
    return frames, data


def _predict(
    cfg: DictConfig,
    perception: Perception,
    frames: FrameSet,
    order: list[np.ndarray],
    score: str | None,
    corrupted: np.ndarray,
) -> dict[str, np.ndarray]:
    """Per frame in drive order: target, mean, var, time, whether corrupted, the novelty p (`score`)."""
    names_all = condition_names(frames.tags, len(frames.labels))
    keys = ("target", "mean", "var", "time_s", "corrupted") + (() if score is None else ("novelty_p",))
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    with stopping.phase("replay"):  # the MC chunks inside each drive's prediction are its safe points
        for n, idx in enumerate(order):
            target = np.asarray(frames.labels[idx], dtype=np.float64)
            dt = frame_dt(frames.time_s[idx], cfg.replay.hz)
            perception.reset(derived_seed(int(cfg.seed), "replay", n), dt)
            images = np.asarray(frames.images[idx])
            mean, var = perception.predict(images, target, [names_all[i] for i in idx])
            got = (target, mean, var, frames.time_s[idx], corrupted[idx])
            for key, value in zip(keys[:5], got, strict=True):
                parts[key].append(np.asarray(value))
            if score is not None:
                parts["novelty_p"].append(np.asarray(perception.novelty(images, score), dtype=np.float64))
    return {k: np.concatenate(v) for k, v in parts.items()}


def _rows(
    cfg: DictConfig,
    arrays: dict[str, np.ndarray],
    values: dict[str, np.ndarray],
    stretches: Stretches,
    *,
    mode: str,
    unit: float,
    level: float,
    score: str | None,
) -> tuple[list[dict[str, Any]], list[np.ndarray]]:
    """The rows at the replay's knobs, then every rule at each mean share of `replay.shares`."""
    r = cfg.replay
    rules: list[Blend] = [ShareRule(float(k), unit, mode) for k in r.kappas]
    if "half_width" in values:
        rules += [ConformalShare(float(t), level) for t in r.tolerances]
    if score is not None:
        rules += [NoveltyShare(float(d), score) for d in r.deltas]
        if "half_width" in values:
            novelty = NoveltyShare(float(cfg.control.delta), score)
            rules += [EitherShare(novelty, ConformalShare(float(t), level)) for t in r.tolerances]
    inter = cfg.control.intervention
    common: dict[str, Any] = {"intervention": (float(inter.threshold), int(inter.steps))}
    common["stretches"] = stretches
    scored = (arrays["target"], arrays["mean"], arrays["human"])
    rows, shares = rule_rows(*scored, rules, values, **common)
    for q in r.shares:
        knobs = {"mode": mode, "var_unit": unit, "level": level, "score": score or ""}
        matched = equal_share_rules(values, float(q), **knobs)
        more, s = rule_rows(*scored, matched, values, target_share=float(q), **common)
        rows, shares = rows + more, shares + s
    return rows, shares


def _corruption(stretches: Stretches, order: list[np.ndarray], frames: FrameSet) -> dict[str, Any]:
    """How many frames the data marks corrupted, and each stretch as [drive, start_s, end_s]."""
    drive, times = np.concatenate([frames.drive[idx] for idx in order]), stretches.times
    return {
        "frames": int(stretches.corrupted.sum()),
        "stretches": [[str(drive[a]), float(times[a]), float(times[b - 1])] for a, b in stretches.runs],
    }


def row_name(r: dict[str, Any]) -> str:
    """A row's rule and knobs, as the console shows it."""
    share = r["share"]
    if share == "conformal":
        knobs = f"tolerance={r['tolerance']:.4g}"
    elif share == "novelty":
        knobs = f"delta={r['delta']:.4g}"
    elif share == "either":
        knobs = f"delta={r['delta']:.4g}|tol={r['tolerance']:.4g}"
    else:
        knobs = "kappa=" + ("inf" if math.isinf(r["kappa"]) else f"{r['kappa']:.4g}")
    return knobs if r["target_share"] is None else f"s={r['target_share']:g} {share} {knobs}"


def _print(r: dict[str, Any]) -> None:
    latency = ""
    if r.get("latencies_s") is not None:
        worst = "missed" if r["latency_s"] is None else f"{r['latency_s']:.2f} s"
        latency = f"  hand-over {worst}  s in/out {r['share_in']:.3f}/{r['share_out'] or 0:.3f}"
    print(
        f"{row_name(r):>34s} {r['policy']:7s} rmse {r['rmse']:.5f}  mae {r['mae']:.5f}  "
        f"mean s {r['mean_share']:.3f}  rmse at the same constant s {r['rmse_same_effort']:.5f}  "
        f"interventions {r['interventions']}{latency}"
    )
