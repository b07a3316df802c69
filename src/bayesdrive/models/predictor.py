"""The predictive distribution of a trained network: what training, evaluation, driving and export ask.

A `Predictor` holds the network, the label scale it regresses in, the variance map fitted on the run's
validation split and the typed sampler settings, and answers "MC samples, mean and variance for these
frames" in 1/m. The uncertainty method (`bayesdrive.methods`) turns the network's T passes into the
predictive: the callers only see mean, variance and the method's named parts.
`checkpoints.load_predictor` builds one from a checkpoint; `SteeringModule.predictor` from a module in
training.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from bayesdrive.mc.sampling import SamplerConfig, mc_samples
from bayesdrive.methods import MCDropout, Method, Predictive
from bayesdrive.metrics.recalibration import Recalibration
from bayesdrive.novelty import NoveltyScorer, layer_features


class Predictor:
    """The predictive of `net` under `method` (MC dropout by default): mean and variance in 1/m, variance
    recalibrated."""

    def __init__(
        self,
        net: nn.Module,
        label_scale: torch.Tensor | float = 1.0,
        recalibration: Recalibration | None = None,
        mc: SamplerConfig | None = None,
        method: Method | None = None,
        novelty: NoveltyScorer | None = None,
    ) -> None:
        self.net = net
        self.label_scale = label_scale  # the module's buffer, if any: it follows set_label_statistics
        self.recalibration = recalibration or Recalibration()
        self.mc = mc or SamplerConfig()
        self.method = method or MCDropout()
        self.novelty = novelty  # the distance-aware score beside the variance (None: not fitted)

    @property
    def stochastic(self) -> bool:
        return bool(getattr(self.net, "stochastic", True))

    def passes(self, samples: int | None = None) -> int:
        """T: `samples`, else `mc.samples`; one pass for a deterministic network."""
        return int(samples or self.mc.samples) if self.stochastic else 1

    @torch.no_grad()
    def outputs(self, x: torch.Tensor, samples: int | None = None) -> torch.Tensor:
        """(T, B[, outputs]) raw network outputs of the stochastic passes, in label scale, float32."""
        mc = self.mc
        return mc_samples(
            self.net,
            x,
            self.passes(samples),
            chunk=mc.chunk,
            precision=mc.precision,
            channels_last=mc.channels_last,
            algorithm=mc.algorithm,
            compile=mc.compile,
        )

    def predictive(self, x: torch.Tensor, samples: int | None = None) -> Predictive:
        """Mean, raw (unrecalibrated) variance and the method's parts per frame."""
        return self.of_outputs(self.outputs(x, samples))

    def of_outputs(self, outputs: torch.Tensor) -> Predictive:
        """The predictive of passes already drawn (T, B, ...), e.g. a prefix of evaluate.py's cached draw."""
        return self.method.predictive(outputs, self.label_scale)

    def raw(self, x: torch.Tensor, samples: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Predictive mean and raw (unrecalibrated) variance per frame."""
        p = self.predictive(x, samples)
        return p.mean, p.var

    def predict(self, x: torch.Tensor, samples: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Mean and recalibrated variance per frame, float64 arrays."""
        mean, var = self.raw(x, samples)
        return mean.double().numpy(), self.recalibration.variance(var.double().numpy())

    def novelty_columns(self, x: torch.Tensor) -> dict[str, np.ndarray]:
        """`novelty_<kind>` scores and `novelty_p_<kind>` p-values per frame (one deterministic pass);
        empty where no scorer is fitted."""
        if self.novelty is None:
            return {}
        features = layer_features(self.net, x, self.novelty.settings.layers)
        return self.novelty.columns({k: v.double().numpy() for k, v in features.items()})
