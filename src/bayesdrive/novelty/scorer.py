"""A fitted novelty scorer: scores at several layers on one scale, and their conformal p-values.

Fitted once after training (`fit_novelty`): each layer's features standardised on the training frames,
each score kind fitted per layer (`scorers`), each layer's score put on one scale by its training frames'
mean and std, and the layers combined by their mean. The validation frames' combined scores are kept: a
frame's p-value is its score's rank among them, p = (1 + #{val >= s}) / (n_val + 1), so on frames
exchangeable with the validation frames P(p <= delta) <= delta, whatever the score: handing over when
p < delta raises a false alarm on familiar frames at rate at most delta.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from bayesdrive.errors import ConfigError, check
from bayesdrive.novelty.scorers import SCORERS, Standardizer


@dataclass
class NoveltyConfig:
    """The `novelty` group (conf/novelty): which scores, read at which layers, fitted how."""

    scores: list[str] = field(default_factory=lambda: ["mahalanobis", "gmm", "knn"])  # []: none
    layers: list[str] = field(default_factory=lambda: ["conv1", "conv2", "conv3", "conv4", "conv5", "fc4"])
    k: int = 10  # knn: the k-th nearest training frame
    components: list[int] = field(default_factory=lambda: [1, 2, 4, 8])  # gmm: sizes tried on validation
    shrinkage: bool = True  # mahalanobis: Ledoit-Wolf covariance (false: empirical, refused if singular)
    delta: float = 0.05  # p-value level the records' false-alarm rate is read at
    max_frames: int = 20000  # training frames a fit reads at most (a seeded subsample beyond)

    def __post_init__(self) -> None:
        for s in self.scores:
            check(s in SCORERS, "novelty.scores", f"a list of {', '.join(SCORERS)}", s)
        check(not self.scores or bool(self.layers), "novelty.layers", "at least one layer", self.layers)
        check(self.k >= 1, "novelty.k", ">= 1", self.k)
        check(all(int(c) >= 1 for c in self.components), "novelty.components", "sizes >= 1", self.components)
        check(0 < self.delta < 1, "novelty.delta", "in (0, 1)", self.delta)
        check(self.max_frames >= 2, "novelty.max_frames", ">= 2", self.max_frames)

    @property
    def enabled(self) -> bool:
        return bool(self.scores)


def p_value(reference: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """Conformal p-value of each score among the reference (validation) scores: (1 + #{ref >= s}) / (n + 1);
    on frames exchangeable with the reference, uniform on {1/(n+1), ..., 1}."""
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
    train_mean: dict[str, float]  # kind -> mean and std of the training frames' scores
    train_std: dict[str, float]


class NoveltyScorer:
    """Combined score per kind (mean over layers of each layer's score in training-frame std units)."""

    def __init__(
        self, settings: NoveltyConfig, layers: dict[str, LayerFit], val_scores: dict[str, np.ndarray]
    ) -> None:
        self.settings, self.layers = settings, layers
        self.val_scores = {k: np.sort(np.asarray(v, np.float64)) for k, v in val_scores.items()}

    @property
    def kinds(self) -> list[str]:
        return list(self.settings.scores)

    def score(self, features: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Kind -> combined score per frame, from `layer_features`' output (the scorer's layers)."""
        out = {}
        for kind in self.kinds:
            z = [
                (fit.scorers[kind].score(fit.standardizer(features[name])) - fit.train_mean[kind])
                / fit.train_std[kind]
                for name, fit in self.layers.items()
            ]
            out[kind] = np.mean(z, axis=0)
        return out

    def p_value(self, kind: str, scores: np.ndarray) -> np.ndarray:
        return p_value(self.val_scores[kind], scores)

    def columns(self, features: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """`novelty_<kind>` and `novelty_p_<kind>` per frame: what predictions files and records hold."""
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
                    "train_mean": fit.train_mean,
                    "train_std": fit.train_std,
                }
                for name, fit in self.layers.items()
            },
            "val_scores": {k: torch.from_numpy(v.copy()) for k, v in self.val_scores.items()},
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> NoveltyScorer:
        settings = NoveltyConfig(**state["settings"])
        layers = {
            name: LayerFit(
                Standardizer.from_state(s["standardizer"]),
                {k: SCORERS[k].from_state(v) for k, v in s["scorers"].items()},
                {k: float(v) for k, v in s["train_mean"].items()},
                {k: float(v) for k, v in s["train_std"].items()},
            )
            for name, s in state["layers"].items()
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


def fit_novelty(
    settings: NoveltyConfig, train: dict[str, np.ndarray], val: dict[str, np.ndarray], seed: int = 0
) -> tuple[NoveltyScorer, dict[str, Any]]:
    """The scorer fitted on training features (a seeded subsample past `max_frames`), and its cost."""
    started = time.perf_counter()
    n = len(next(iter(train.values())))
    if n < 2:
        raise ConfigError(f"novelty: the training split has {n} frame(s); a novelty scorer needs >= 2")
    rows = np.arange(n)
    if n > settings.max_frames:
        rows = np.sort(np.random.default_rng(seed).choice(n, settings.max_frames, replace=False))
    layers = {}
    for name in settings.layers:
        standardizer = Standardizer.fit(train[name][rows])
        x, v = standardizer(train[name][rows]), standardizer(val[name])
        fits, mean, std = {}, {}, {}
        for kind in settings.scores:
            fits[kind] = SCORERS[kind].fit(
                x, v, k=settings.k, components=settings.components, shrinkage=settings.shrinkage,
                seed=seed, layer=name,
            )  # fmt: skip
            s = fits[kind].train_score(x)
            mean[kind], std[kind] = float(s.mean()), float(max(s.std(), 1e-12))
        layers[name] = LayerFit(standardizer, fits, mean, std)
    scorer = NoveltyScorer(settings, layers, {})
    scorer.val_scores = {k: np.sort(s) for k, s in scorer.score(val).items()}
    info = {
        "fit_s": round(time.perf_counter() - started, 3),
        "train_frames": int(len(rows)),
        "val_frames": int(len(next(iter(val.values())))),
        "bytes": scorer.size_bytes(),
        "gmm_components": {name: int(fit.scorers["gmm"].mixture.n_components) for name, fit in layers.items()}
        if "gmm" in settings.scores
        else None,
    }
    return scorer, info
