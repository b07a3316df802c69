"""Uncertainty methods, one module each, chosen by the `method` config group (conf/method)."""

from bayesdrive.methods.base import Method, Predictive
from bayesdrive.methods.ensemble import Ensemble, EnsembleNet
from bayesdrive.methods.evidential import Evidential
from bayesdrive.methods.gaussian_head import GaussianHead
from bayesdrive.methods.mc_dropout import MCDropout
from bayesdrive.methods.mixture import Mixture

__all__ = [
    "Ensemble",
    "EnsembleNet",
    "Evidential",
    "GaussianHead",
    "MCDropout",
    "Method",
    "Mixture",
    "Predictive",
]
