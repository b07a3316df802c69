"""Structured-config schemas of the four apps: Hydra checks types on merge, `validate` checks ranges.

One dialect: `train.yaml`, `evaluate.yaml`, `drive.yaml` and `export.yaml` each start from their schema
(`train_schema`, `evaluate_schema`, `drive_schema`, `export_schema`) and share the groups `paths`,
`logger` (`logger=wandb` logs any app's job to W&B), `human` (the simulated driver) and the `mc` node
(`mc.sampling.SamplerConfig`: how the MC-dropout passes run, its defaults held there once, beside the
sampler). Errors are one line
naming the key, the library's own checks (`bayesdrive.errors.check`) included.
Registering the schemas happens on import; each app imports this module before Hydra composes.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import hydra
from hydra.core.config_store import ConfigStore
from hydra.experimental.callback import Callback
from omegaconf import MISSING, DictConfig, OmegaConf

from bayesdrive.conformal.online import ConformalConfig
from bayesdrive.data.corruptions import FAMILIES, NAMES, CorruptionConfig
from bayesdrive.errors import ConfigError, check, unwrapped_input_errors
from bayesdrive.mc.dropout import KINDS
from bayesdrive.mc.sampling import SamplerConfig
from bayesdrive.metrics.recalibration import KINDS as RECALIBRATIONS
from bayesdrive.novelty.scorer import NoveltyConfig


@dataclass
class KeepProb:
    conv: float = 0.9  # the paper's keep probabilities
    fc: float = 0.5


@dataclass
class DropoutConfig:
    """The `dropout` group: each conf/dropout option names its kind, the rest defaults here."""

    kind: str = "spatial"
    keep_prob: KeepProb = field(default_factory=KeepProb)
    # Dropout curriculum over the first optimiser steps: half of them without noise, then a linear ramp.
    warmup_steps: int = 250

    def __post_init__(self) -> None:
        check(self.kind in KINDS, "dropout.kind", f"one of {', '.join(KINDS)}", self.kind)
        for layer in ("conv", "fc"):
            p = getattr(self.keep_prob, layer)
            check(0.0 < p <= 1.0, f"dropout.keep_prob.{layer}", "in (0, 1]", p)
        check(self.warmup_steps >= 0, "dropout.warmup_steps", ">= 0", self.warmup_steps)


@dataclass
class MCConfig(SamplerConfig):
    """Training's sampler settings, plus the short validation inside fit and the variance map it fits."""

    val_samples: int = 10  # T of the per-epoch validation inside fit (loss curve, checkpointing)
    tau_inv: float = 0.0  # fixed homoscedastic noise variance added to the MC variance (1/m^2)
    recalibration: str = "none"  # none | tau | scale | isotonic, fitted on the final validation

    def __post_init__(self) -> None:
        super().__post_init__()
        check(self.val_samples >= 1, "mc.val_samples", ">= 1", self.val_samples)
        check(self.tau_inv >= 0.0, "mc.tau_inv", ">= 0", self.tau_inv)
        check(
            self.recalibration in RECALIBRATIONS,
            "mc.recalibration",
            f"one of {', '.join(RECALIBRATIONS)}",
            self.recalibration,
        )


@dataclass
class TrainConfig:
    task_name: str = "train"
    seed: int = 0
    optimized_metric: Any = "val/rmse"  # "<split>/<metric>", or a list of them (multi-objective search)
    ckpt_path: str | None = None
    train: bool = True
    test: bool = True
    dropout: DropoutConfig = field(default_factory=DropoutConfig)
    mc: MCConfig = field(default_factory=MCConfig)
    method: Any = None  # the uncertainty method (conf/method, bayesdrive.methods); checks its own values
    conformal: ConformalConfig = field(default_factory=ConformalConfig)  # the test pass's intervals
    novelty: NoveltyConfig = field(default_factory=NoveltyConfig)  # fitted after training
    model: Any = None
    data: Any = None
    vehicle: Any = None  # steering geometry of the logs' car (conf/vehicle)
    trainer: Any = None
    logger: Any = None
    callbacks: Any = None
    paths: Any = None
    trial: Any = None  # set by the Optuna sweeper: {storage, study_name, number}


# ---- drive.py ---------------------------------------------------------------------------------------
# Values of these sections live in conf/drive.yaml and conf/control; the schema holds types and ranges.
@dataclass
class SimConfig:
    """The closed-loop episode."""

    hz: float = MISSING
    duration_s: float = MISSING
    speed_mps: float = MISSING
    max_wheel_rate_deg_s: float = MISSING
    half_width_m: float = MISSING
    departure_m: float = MISSING
    abort_m: float = MISSING
    road_seed: int = MISSING
    image_size: list[int] = MISSING
    conditions: Any = MISSING  # [[start time s, condition], ...]


@dataclass
class InterventionConfig:
    threshold: float = MISSING
    steps: int = MISSING


@dataclass
class ControlConfig:
    """The share rule (conf/control); kappa is unitless: Var is first divided by `var_unit`."""

    kappa: float = MISSING
    share: str = MISSING
    var_unit: float | None = None
    uncertainty: str = (
        "total"  # total | epistemic: the variance the rule reads (epistemic: the method's part)
    )
    net_feedback: bool = MISSING
    feedback: Any = MISSING
    intervention: InterventionConfig = field(default_factory=InterventionConfig)
    # share=conformal: s = 1 where the conformal half-width at `level` (one of conformal.levels) > tolerance
    tolerance: float = 0.01  # 1/m
    level: float = 0.95
    # share=novelty: s = 1 where the frame's novelty p-value of `score` (one of the checkpoint scorer's
    # kinds) is <= delta; share=either: where that or the conformal rule hands over
    delta: float = 0.05
    score: str = "gmm_conditions"


@dataclass
class OutputConfig:
    plot: bool = MISSING
    animation: bool = MISSING
    animation_every: int = MISSING
    animation_scale: int = MISSING


@dataclass
class ReplayConfig:
    split: str = MISSING
    hz: float | None = MISSING  # null: from the log's time stamps
    kappas: list[float] = MISSING
    tolerances: list[float] = MISSING  # 1/m, rows of the conformal rule where conformal.kind is set
    deltas: list[float] = MISSING  # rows of the novelty rule where the replay reads p-values
    shares: list[float] = MISSING  # mean human shares every rule is also set to, so the rules compare


DRIVE_TASKS = ("episode", "replay")
UNCERTAINTIES = ("total", "epistemic")


@dataclass
class DriveConfig:
    task_name: str = "drive"
    task: str = "episode"
    seed: int = 0
    ckpt: str | None = None
    sim: SimConfig = field(default_factory=SimConfig)
    perception: Any = None  # the oracle's variances (ckpt=null)
    output: OutputConfig = field(default_factory=OutputConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    corruption: CorruptionConfig = field(default_factory=CorruptionConfig)  # of task=replay's frames
    control: ControlConfig = field(default_factory=ControlConfig)
    mc: SamplerConfig = field(default_factory=SamplerConfig)  # T per frame; the checkpoint brings its map
    conformal: ConformalConfig = field(default_factory=ConformalConfig)
    human: Any = None
    vehicle: Any = None
    data: Any = None
    logger: Any = None
    callbacks: Any = None
    paths: Any = None


# ---- evaluate.py ------------------------------------------------------------------------------------
@dataclass
class EvaluateMCConfig(SamplerConfig):
    """The sampler, plus the T grid read off one draw and the seeded blocks it is drawn (and cached) in.

    Training's keys (val_samples, tau_inv, recalibration) are not here: a checkpoint brings its fitted map,
    and a data source's training recipe (conf/data/recipe) is composed by train.py only.
    """

    t_grid: list[int] = MISSING
    block: int = MISSING
    cache: bool = MISSING


@dataclass
class EvaluateConfig:
    """Values in conf/evaluate.yaml; kappa is unitless as in drive.py (control/recorded.py)."""

    task_name: str = "evaluate"
    ckpt: str = MISSING
    split: str = MISSING
    preprocess: str = MISSING
    seed: int = 0
    mc: EvaluateMCConfig = field(default_factory=EvaluateMCConfig)
    conformal: ConformalConfig = field(default_factory=ConformalConfig)
    novelty: NoveltyConfig = field(default_factory=NoveltyConfig)  # fitted here where a checkpoint has none
    corruption: CorruptionConfig = field(default_factory=CorruptionConfig)  # of the evaluated frames
    kappa: list[float] = MISSING
    human: Any = None
    vehicle: Any = None
    data: Any = None
    paths: Any = None


# ---- export.py --------------------------------------------------------------------------------------
EXPORT_FORMATS = ("onnx", "torchscript")
ONNX_OPSETS = (7, 20)  # what the TorchScript-based ONNX exporter writes (RandomUniformLike is in all)


@dataclass
class ExportConfig:
    """Values in conf/export.yaml: the checkpoint's MC predictor as one file for the car."""

    task_name: str = "export"
    ckpt: str = MISSING  # a trained checkpoint (.ckpt); its run config rebuilds the network
    format: str = "onnx"  # onnx | torchscript
    samples: int | None = None  # T inside the graph; null: the checkpoint's mc.samples
    opset: int = 17  # ONNX opset
    output: str | None = None  # file to write; null: <run dir>/steering_mc.onnx or .pt
    paths: Any = None


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="drive_schema", node=DriveConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(name="export_schema", node=ExportConfig)
    for name in FAMILIES:  # `corruption=<name>`: one option per family (conf/corruption/none.yaml: none)
        cs.store(group="corruption", name=name, node={"name": name})


# ---- renamed keys: refused where a user sets them, read where an old run saved them -----------------
RENAMED = {"mc.method": "mc.algorithm"}  # old key -> new key
_SAVED_UNDER = ((), ("model",))  # where a run config holds the `mc` node: its own, and the module's copy


def check_renamed(overrides: Iterable[str]) -> None:
    """Refuse an override of a renamed key in one line naming the new key. Hydra's own merge error for an
    unknown key spans several lines and names only the old one; this runs before Hydra composes."""
    for override in overrides:
        key = override.split("=", 1)[0].lstrip("+~").removeprefix("hydra.sweeper.params.")
        if key in RENAMED:
            raise ConfigError(f"{key} was renamed {RENAMED[key]}")
        if key == "corruption":  # Hydra's own error for an unknown option lists the options a line each
            value = override.split("=", 1)[1] if "=" in override else ""
            for name in value.removeprefix("choice(").removesuffix(")").split(","):
                check(name.strip() in NAMES, "corruption", f"one of {', '.join(NAMES)}", name.strip())


def exit_on_renamed(overrides: Iterable[str]) -> None:
    """`check_renamed` as an app answers: one line `error: ...` on stderr, a non-zero exit. Each app calls
    it on its command line before Hydra composes; it also refuses a `corruption=` of no family."""
    try:
        check_renamed(overrides)
    except ConfigError as err:
        sys.exit(f"error: {err}")


class RenamedKeys(Callback):
    """A sweep file's parameters (`hydra.sweeper.params`) checked before the first job composes."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        params = OmegaConf.select(config, "hydra.sweeper.params") or {}
        exit_on_renamed(
            f"{key}={value}" if key == "corruption" else f"{key}=" for key, value in params.items()
        )


# Keys a run config gained after checkpoints were already saved, with the value the code then used.
ADDED = {"model.dropout_warmup_steps": 0, "model.channels_last": False}


def upgrade_run_config(config: dict[str, Any]) -> dict[str, Any]:
    """A run config saved before a key was renamed or added, in today's names and with the value the code
    used then: old checkpoints keep loading and predict as they did."""
    for key, value in ADDED.items():
        *section, leaf = key.split(".")
        node: Any = config
        for part in section:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict) and "_target_" in node:
            node.setdefault(leaf, value)
    for old, new in RENAMED.items():
        *section, old_leaf = old.split(".")
        new_leaf = new.rsplit(".", 1)[1]  # a rename within its section
        for prefix in _SAVED_UNDER:
            node = config
            for part in (*prefix, *section):
                node = node.get(part) if isinstance(node, dict) else None
            if isinstance(node, dict) and old_leaf in node:
                node[new_leaf] = node.pop(old_leaf)
    return config


def check_sections(cfg: DictConfig, keys: Iterable[str]) -> None:
    """Run the range checks (`__post_init__`) of these schema'd sections."""
    for key in keys:
        OmegaConf.to_object(cfg[key])


def _check_common(cfg: DictConfig) -> None:
    check(cfg.seed >= 0, "seed", ">= 0", cfg.seed)
    wandb_mode = OmegaConf.select(cfg, "logger.wandb.mode")
    check(
        wandb_mode in (None, "online", "offline", "disabled"),
        "logger.wandb.mode",
        "online, offline, disabled or null (null: WANDB_MODE, else online with an API key)",
        wandb_mode,
    )


def check_method(cfg: DictConfig) -> None:
    """Build the `method` once: each method checks its own values, one line naming the key."""
    if cfg.get("method") is None:
        return
    with unwrapped_input_errors():
        hydra.utils.instantiate(cfg.method)


def validate(cfg: DictConfig) -> None:
    """Range checks of `train.py`'s schema'd sections (type checks already happened on merge)."""
    check_sections(cfg, ("dropout", "mc", "conformal", "novelty"))
    check_method(cfg)
    _check_common(cfg)
    check(
        cfg.mc.algorithm != "factored" or cfg.dropout.kind in ("spatial", "gaussian_spatial", "none"),
        "mc.algorithm",
        "auto or batched with per-element dropout (factored needs spatial)",
        cfg.mc.algorithm,
    )


def validate_drive(cfg: DictConfig) -> None:
    """Range checks of `drive.py`'s schema'd sections."""
    check(cfg.task in DRIVE_TASKS, "task", f"one of {', '.join(DRIVE_TASKS)}", cfg.task)
    check_sections(cfg, ("mc", "conformal", "corruption"))
    name = cfg.corruption.name  # a corruption acts on a log's frames: task=replay
    check(cfg.task == "replay" or name == "none", "corruption", "none in the closed loop", name)
    _check_common(cfg)
    for key in ("departure_m", "abort_m", "half_width_m"):
        check(cfg.sim[key] > 0, f"sim.{key}", "> 0", cfg.sim[key])
    check(
        cfg.control.uncertainty in UNCERTAINTIES,
        "control.uncertainty",
        f"one of {', '.join(UNCERTAINTIES)}",
        cfg.control.uncertainty,
    )
    inter = cfg.control.intervention
    check(0 <= inter.threshold <= 1, "control.intervention.threshold", "in [0, 1]", inter.threshold)
    check(inter.steps >= 0, "control.intervention.steps", ">= 0", inter.steps)
    _check_conformal_share(cfg)
    if cfg.control.share in ("novelty", "either"):  # the score is the checkpoint's to name (build_rule)
        share = cfg.control.share
        check(cfg.ckpt is not None, "control.share", f"a network's rule (ckpt=...): {share}", share)
    deltas, shares = list(cfg.replay.deltas), list(cfg.replay.shares)
    check(all(0 <= d < 1 for d in deltas), "replay.deltas", "a list of values in [0, 1)", deltas)
    check(all(0 <= q <= 1 for q in shares), "replay.shares", "a list of values in [0, 1]", shares)
    every = cfg.output.animation_every
    check(every >= 1, "output.animation_every", ">= 1", every)


def _check_conformal_share(cfg: DictConfig) -> None:
    """The conformal share rule's values, and that its intervals exist and match what it reads."""
    c, conformal = cfg.control, cfg.conformal
    check(c.tolerance > 0, "control.tolerance", "> 0 (1/m)", c.tolerance)
    tolerances = list(cfg.replay.tolerances)
    check(all(t > 0 for t in tolerances), "replay.tolerances", "a list of values > 0 (1/m)", tolerances)
    if c.share in ("conformal", "either") and conformal.kind == "none":
        raise ConfigError(
            f"control.share={c.share} needs conformal intervals, got conformal.kind=none "
            f"(control={c.share} selects conformal=aci; or conformal=split, dtaci, pid)"
        )
    if conformal.kind == "none":
        return
    levels = [float(v) for v in conformal.levels]  # the level the intervals of drive and replay are read at
    known = any(math.isclose(c.level, v) for v in levels)
    check(known, "control.level", f"one of conformal.levels {levels}", c.level)
    if c.share in ("conformal", "either") and c.uncertainty != "total" and conformal.score != "residual":
        raise ConfigError(
            f"control.uncertainty={c.uncertainty} with control.share={c.share}: the validation frames' score "
            "reads the total variance; set conformal.score=residual"
        )


def validate_evaluate(cfg: DictConfig) -> None:
    """Range checks of `evaluate.py`'s schema'd sections."""
    check(cfg.split in ("val", "test", "all"), "split", "val, test or all", cfg.split)
    if cfg.split == "all" and cfg.get("data") is None:
        raise ConfigError(
            "split=all needs data=<source> data.root=<logs> (the checkpoint's own logs hold its training)"
        )
    check(cfg.preprocess in ("checkpoint", "data"), "preprocess", "checkpoint or data", cfg.preprocess)
    check_sections(cfg, ("mc", "conformal", "novelty", "corruption"))
    check(cfg.mc.block >= 1, "mc.block", ">= 1", cfg.mc.block)
    check(all(t >= 1 for t in cfg.mc.t_grid), "mc.t_grid", "integers >= 1", list(cfg.mc.t_grid))
    check(all(k >= 0 for k in cfg.kappa), "kappa", "a list of values >= 0", list(cfg.kappa))
    _check_common(cfg)


def validate_export(cfg: DictConfig) -> None:
    """Range checks of `export.py`'s config (type checks already happened on merge)."""
    check(cfg.format in EXPORT_FORMATS, "format", f"one of {', '.join(EXPORT_FORMATS)}", cfg.format)
    check(cfg.samples is None or cfg.samples >= 1, "samples", ">= 1 or null", cfg.samples)
    low, high = ONNX_OPSETS
    check(low <= cfg.opset <= high, "opset", f"in [{low}, {high}]", cfg.opset)


register()
