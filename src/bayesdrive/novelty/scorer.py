"""A fitted novelty scorer: every layer's score read two-sided, the layers combined by their maximum, and
a conformal p-value calibrated on frames the scorer never saw.

Fitted once after training (`fit_novelty`):

1. Each layer's features are standardised on the training frames and each score kind is fitted on them
   (`scorers`; the GMM's size is chosen on the validation frames' likelihood).
2. *Calibration frames* are frames scored by a scorer fitted without them: the validation frames, and
   every training frame out of fold (the training frames dealt, `fold_frames` consecutive frames at a
   time, into `folds` folds; each fold scored by the layer refitted on the others). Scored in sample, a
   training frame reads more familiar than any new frame; the validation block alone is one stretch of
   road, and every other stretch reads unfamiliar against it (a third of a later stretch of the same
   drive was flagged at p <= 0.05). Out of fold, the whole training drive says how unusual a frame of a
   familiar road and familiar conditions is.
3. Each layer's score is read against the calibration frames on the cube-root scale of its depth
   (`scorers`: near normal on familiar frames): z = (t - median) / (IQR / 1.349), two-sided |z|. A
   distance to the centre of the training cloud cannot tell "typical" from "collapsed": in d dimensions
   familiar frames lie near sqrt(d) from the centre, and a dark or flat frame whose pre-activations fall
   back to the biases lies much closer, with a *higher* density. The typicality test (Nalisnick et al.
   2019) reads both tails.
4. A score is the maximum over the layers (all of them, or a group's: `conditions` = the frame's own
   statistics and the first convolutions, `scenery` = the deeper layers), so one layer that sees a change
   cannot be averaged out by five that do not (the mean diluted `conv1`'s contrast maps on darkened
   frames).
5. The p-value is the score's rank among the calibration frames' scores, p = (1 + #{cal >= s}) /
   (n_cal + 1). The maximum is calibrated as a whole, so no Bonferroni loss, no dependence assumption
   between layers (Simes, Fisher) and no asymptotics (Cauchy). The calibration scores come from scorers
   fitted on a little less data than the final one, so on exchangeable frames the p-value errs on the
   conservative side (cross-conformal prediction, Vovk 2015); tested, not assumed, in tests/novelty.

`reading=one_sided combine=mean folds=0` is the earlier score (upper tail, mean over layers, validation
frames only).
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from bayesdrive.errors import ConfigError, check
from bayesdrive.novelty.scorers import SCORERS, Standardizer

log = logging.getLogger(__name__)

READINGS = ("two_sided", "one_sided")
COMBINATIONS = ("max", "mean")
IQR_TO_STD = 1.349  # the interquartile range of a standard normal


@dataclass
class NoveltyConfig:
    """The `novelty` group (conf/novelty): which scores, read at which layers, fitted how."""

    scores: list[str] = field(default_factory=lambda: ["mahalanobis", "gmm", "knn"])  # []: none
    layers: list[str] = field(
        default_factory=lambda: ["frame", "conv1", "conv2", "conv3", "conv4", "conv5", "fc4"]
    )
    reading: str = "two_sided"  # two_sided | one_sided: a layer's score far below the familiar also counts
    combine: str = "max"  # max | mean over the layers
    k: int = 10  # knn: the k-th nearest training frame
    components: list[int] = field(default_factory=lambda: [1, 2, 4, 8])  # gmm: sizes tried on validation
    shrinkage: bool = True  # mahalanobis: Ledoit-Wolf covariance (false: empirical, refused if singular)
    delta: float = 0.05  # p-value level the records' false-alarm rate is read at
    max_frames: int = 20000  # training frames a fit reads at most (a seeded subsample beyond)
    folds: int = 5  # training folds scored out of fold to calibrate on (0: validation only)
    fold_frames: int = 20  # consecutive training frames dealt to one fold at a time
    # name -> layers: each group is also a score of its own, `<kind>_<group>` (its layers among `layers`)
    groups: dict[str, list[str]] = field(
        default_factory=lambda: {
            "conditions": ["frame", "conv1", "conv2"],
            "scenery": ["conv3", "conv4", "conv5", "fc4"],
        }
    )

    def __post_init__(self) -> None:
        for s in self.scores:
            check(s in SCORERS, "novelty.scores", f"a list of {', '.join(SCORERS)}", s)
        check(not self.scores or bool(self.layers), "novelty.layers", "at least one layer", self.layers)
        check(self.reading in READINGS, "novelty.reading", " or ".join(READINGS), self.reading)
        check(self.combine in COMBINATIONS, "novelty.combine", " or ".join(COMBINATIONS), self.combine)
        check(self.k >= 1, "novelty.k", ">= 1", self.k)
        check(all(int(c) >= 1 for c in self.components), "novelty.components", "sizes >= 1", self.components)
        check(0 < self.delta < 1, "novelty.delta", "in (0, 1)", self.delta)
        check(self.max_frames >= 2, "novelty.max_frames", ">= 2", self.max_frames)
        check(self.folds != 1 and self.folds >= 0, "novelty.folds", "0 or >= 2", self.folds)
        check(self.fold_frames >= 1, "novelty.fold_frames", ">= 1", self.fold_frames)
        for group in self.groups:
            check(group.isidentifier(), "novelty.groups", "names of letters, digits and _", group)

    def group_layers(self) -> dict[str, list[str]]:
        """Score name suffix -> layers: '' for every layer, each group's among `layers` (empty ones out)."""
        groups = {f"_{g}": [n for n in self.layers if n in members] for g, members in self.groups.items()}
        return {"": list(self.layers)} | {g: members for g, members in groups.items() if members}

    @property
    def enabled(self) -> bool:
        return bool(self.scores)


def p_value(reference: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """Conformal p-value of each score among the reference (calibration) scores: (1 + #{ref >= s}) /
    (n + 1); on frames exchangeable with the reference, uniform on {1/(n+1), ..., 1}."""
    ref = np.sort(np.asarray(reference, np.float64))
    above = len(ref) - np.searchsorted(ref, np.asarray(scores, np.float64), side="left")
    return (1.0 + above) / (len(ref) + 1.0)


def variance_columns(val_var: np.ndarray, var: np.ndarray) -> dict[str, np.ndarray]:
    """The variance read the same way: its p-value among the validation frames' variances, and a
    two-sided reading (a variance far *below* the validation frames' also counts as unfamiliar)."""
    val_var, var = np.asarray(val_var, np.float64), np.asarray(var, np.float64)
    below = np.searchsorted(np.sort(val_var), var, side="right") / max(len(val_var), 1)
    two_sided = np.abs(below - 0.5)
    val_below = np.searchsorted(np.sort(val_var), val_var, side="right") / max(len(val_var), 1)
    return {
        "novelty_p_var": p_value(val_var, var),
        "novelty_var_two_sided": two_sided,
        "novelty_p_var_two_sided": p_value(np.abs(val_below - 0.5), two_sided),
    }


@dataclass
class LayerFit:
    standardizer: Standardizer
    scorers: dict[str, Any]  # kind -> fitted scorer
    center: dict[str, float]  # kind -> median and robust spread of the reference half's scores
    spread: dict[str, float]


class NoveltyScorer:
    """Per kind: each layer's score in reference-spread units, read two-sided, combined over the layers
    (all of them, and each group's)."""

    def __init__(
        self, settings: NoveltyConfig, layers: dict[str, LayerFit], val_scores: dict[str, np.ndarray]
    ) -> None:
        self.settings, self.layers = settings, layers
        self.val_scores = {k: np.sort(np.asarray(v, np.float64)) for k, v in val_scores.items()}

    @property
    def names(self) -> list[str]:
        """Every score this scorer gives: `<kind>` over all layers, `<kind>_<group>` over a group's."""
        return [kind + suffix for kind in self.settings.scores for suffix in self.settings.group_layers()]

    def layer_readings(self, kind: str, features: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Layer -> its z of `kind` per frame, against the reference frames' median and spread."""
        return {
            name: (_reading(fit.scorers[kind], fit.standardizer(features[name])) - fit.center[kind])
            / fit.spread[kind]
            for name, fit in self.layers.items()
        }

    def score(self, features: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Score name -> combined score per frame, from `layer_features`' output (the scorer's layers)."""
        return {
            name: s
            for kind in self.settings.scores
            for name, s in combined(self.settings, kind, self.layer_readings(kind, features)).items()
        }

    def p_value(self, name: str, scores: np.ndarray) -> np.ndarray:
        return p_value(self.val_scores[name], scores)

    def columns(self, features: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """`novelty_<name>` and `novelty_p_<name>` per frame: what predictions files and records hold."""
        scores = self.score(features)
        return {f"novelty_{k}": s for k, s in scores.items()} | {
            f"novelty_p_{k}": self.p_value(k, s) for k, s in scores.items()
        }

    def state(self) -> dict[str, Any]:
        return {
            "settings": asdict(self.settings),
            "layers": {
                name: {
                    "standardizer": fit.standardizer.state(),
                    "scorers": {k: s.state() for k, s in fit.scorers.items()},
                    "center": fit.center,
                    "spread": fit.spread,
                }
                for name, fit in self.layers.items()
            },
            "val_scores": {k: torch.from_numpy(v.copy()) for k, v in self.val_scores.items()},
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> NoveltyScorer | None:
        """The stored scorer; None for one stored before the two-sided reading (evaluate.py fits anew)."""
        layer_states = state["layers"]
        if any("center" not in s for s in layer_states.values()):
            log.warning("novelty: the checkpoint's scorer predates the two-sided reading; it is not used")
            return None
        settings = NoveltyConfig(**state["settings"])
        layers = {
            name: LayerFit(
                Standardizer.from_state(s["standardizer"]),
                {k: SCORERS[k].from_state(v) for k, v in s["scorers"].items()},
                {k: float(v) for k, v in s["center"].items()},
                {k: float(v) for k, v in s["spread"].items()},
            )
            for name, s in layer_states.items()
        }
        return cls(settings, layers, {k: v.numpy() for k, v in state["val_scores"].items()})

    def size_bytes(self) -> int:
        """Bytes of the stored state's arrays (what the scorer adds to a checkpoint)."""
        total = 0

        def walk(node: Any) -> None:
            nonlocal total
            if isinstance(node, torch.Tensor):
                total += node.numel() * node.element_size()
            elif isinstance(node, dict):
                for v in node.values():
                    walk(v)

        walk(self.state())
        return total


def combined(settings: NoveltyConfig, kind: str, z: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """`<kind>` and `<kind>_<group>` from the layers' z: |z| (two-sided) or z, their max (or mean)."""
    combine = np.max if settings.combine == "max" else np.mean
    read = np.abs if settings.reading == "two_sided" else np.asarray
    return {
        kind + suffix: combine(np.stack([read(z[name]) for name in members]), axis=0)
        for suffix, members in settings.group_layers().items()
    }


def _reading(scorer: Any, x: np.ndarray) -> np.ndarray:
    """The cube root of the scorer's depth: the scale on which both tails are read."""
    return np.cbrt(scorer.depth(x))


def _location(scores: np.ndarray) -> tuple[float, float]:
    """Median and IQR-based spread: robust to the few odd frames any drive has."""
    q1, median, q3 = np.percentile(scores, [25, 50, 75])
    spread = (q3 - q1) / IQR_TO_STD
    return float(median), float(spread if spread > 1e-12 else max(np.std(scores), 1e-12))


def _fit_kind(
    settings: NoveltyConfig, kind: str, train: np.ndarray, val: np.ndarray, seed: int, layer: str
) -> Any:
    return SCORERS[kind].fit(
        train, val, k=settings.k, components=settings.components, shrinkage=settings.shrinkage, seed=seed,
        layer=layer,
    )  # fmt: skip


def _fit_layer(
    settings: NoveltyConfig,
    train: np.ndarray,
    val: np.ndarray,
    folds: list[np.ndarray],
    seed: int,
    layer: str,
) -> tuple[LayerFit, dict[str, np.ndarray]]:
    """One layer's scorers on every training frame, and each kind's readings of the calibration frames:
    the validation frames by those scorers, each fold's training frames by scorers refitted without it."""
    standardizer = Standardizer.fit(train)
    scorers = {kind: _fit_kind(settings, kind, standardizer(train), standardizer(val), seed, layer)
               for kind in settings.scores}  # fmt: skip
    parts = {kind: [_reading(scorer, standardizer(val))] for kind, scorer in scorers.items()}
    for fold in folds:
        rest = np.setdiff1d(np.arange(len(train)), fold)
        st = Standardizer.fit(train[rest])
        for kind, scorer in scorers.items():
            refit = (
                scorer.refit(st(train[rest]), seed)  # the size chosen on all frames, warm-started
                if kind == "gmm"
                else _fit_kind(settings, kind, st(train[rest]), st(val), seed, layer)
            )
            parts[kind].append(_reading(refit, st(train[fold])))
    readings = {kind: np.concatenate(p) for kind, p in parts.items()}
    if not len(next(iter(readings.values()))):  # no validation frame, no fold: the training frames
        readings = {kind: _reading(scorer, standardizer(train)) for kind, scorer in scorers.items()}
    located = {kind: _location(r) for kind, r in readings.items()}
    center, spread = {k: v[0] for k, v in located.items()}, {k: v[1] for k, v in located.items()}
    z = {kind: (r - center[kind]) / spread[kind] for kind, r in readings.items()}
    return LayerFit(standardizer, scorers, center, spread), z


def fit_novelty(
    settings: NoveltyConfig, train: dict[str, np.ndarray], val: dict[str, np.ndarray], seed: int = 0
) -> tuple[NoveltyScorer, dict[str, Any]]:
    """The scorer fitted on the training features (a seeded subsample past `max_frames`), read and
    calibrated on out-of-fold training frames and the validation frames; and its cost."""
    started = time.perf_counter()
    n = len(next(iter(train.values())))
    if n < 2:
        raise ConfigError(f"novelty: the training split has {n} frame(s); a novelty scorer needs >= 2")
    rows = np.arange(n)
    if n > settings.max_frames:
        rows = np.sort(np.random.default_rng(seed).choice(n, settings.max_frames, replace=False))
    position = np.arange(len(rows)) // settings.fold_frames % max(settings.folds, 1)
    folds = [np.flatnonzero(position == k) for k in range(settings.folds)]
    folds = [f for f in folds if 0 < len(f) < len(rows) - settings.k]
    layers, z = {}, {}
    for name in settings.layers:
        layers[name], z[name] = _fit_layer(settings, train[name][rows], val[name], folds, seed, name)
    calibration = {}
    for kind in settings.scores:
        calibration |= combined(settings, kind, {name: z[name][kind] for name in layers})
    scorer = NoveltyScorer(settings, layers, calibration)
    info = {
        "fit_s": round(time.perf_counter() - started, 3),
        "train_frames": int(len(rows)),
        "val_frames": int(len(next(iter(val.values())))),
        "calibration_frames": int(len(next(iter(calibration.values())))),
        "folds": len(folds),
        "bytes": scorer.size_bytes(),
        "gmm_components": {name: int(fit.scorers["gmm"].mixture.n_components) for name, fit in layers.items()}
        if "gmm" in settings.scores
        else None,
    }
    return scorer, info
