"""Novelty: how far a frame's features lie from the training frames', where the variance cannot tell."""

from bayesdrive.novelty.features import check_layers, layer_features, loader_features, tapped_layers
from bayesdrive.novelty.scorer import NoveltyConfig, NoveltyScorer, fit_novelty

__all__ = [
    "NoveltyConfig",
    "NoveltyScorer",
    "check_layers",
    "fit_novelty",
    "layer_features",
    "loader_features",
    "tapped_layers",
]
