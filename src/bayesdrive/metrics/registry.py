"""Every reported metric once: its name, which way is better, its unit, and the views that show it.

The console summary, the sweep comparison, the W&B report, the heat maps and evaluate's T curves (CSV and
figures) all take their metric lists from here, so adding a metric (or a later uncertainty method's own)
is one entry. Names are those of `split_metrics` (per split), `baseline_rmse`, `convergence_summary` and
the job record.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    name: str
    better: str  # lower | higher | nominal (a coverage: nearest its level)
    unit: str  # "" for unitless
    doc: str


_ALL = (
    Metric("rmse", "lower", "1/m", "root mean squared error of the predictive mean"),
    Metric("mae", "lower", "1/m", "mean absolute error of the predictive mean"),
    Metric("nll", "lower", "", "mean Gaussian negative log-likelihood"),
    Metric("mue", "lower", "m", "mean uncertainty error mean(|y - mu| / Var) (the paper's)"),
    Metric("mue_median", "lower", "m", "median of |y - mu| / Var"),
    Metric("calibration_error", "lower", "", "mean |expected - observed| quantile coverage, 20 levels"),
    Metric("z_abs", "nominal", "", "mean |z|; 0.798 for a calibrated Gaussian"),
    Metric("z_sq", "nominal", "", "mean z^2; 1 for a calibrated Gaussian"),
    Metric("coverage_68", "nominal", "", "fraction inside the central 68% interval"),
    Metric("coverage_95", "nominal", "", "fraction inside the central 95% interval"),
    Metric("spearman", "higher", "", "rank correlation of |error| and sigma"),
    Metric("ause", "lower", "1/m", "area under the sparsification error"),
    Metric("sharpness", "lower", "1/m", "sqrt(mean Var): how narrow the predictive is"),
    Metric("aleatoric_var", "lower", "1/m^2", "mean aleatoric (noise) variance, where the method has one"),
    Metric("epistemic_var", "lower", "1/m^2", "mean epistemic (model) variance, where the method has one"),
    Metric("weight_spread", "lower", "", "mixture weights' mean standard deviation over the T passes"),
    Metric(
        "multimodal_fraction",
        "nominal",
        "",
        "frames with 2 heavy mixture components apart by > sigma_i + sigma_j",
    ),
    Metric("density_spearman", "higher", "", "rank correlation of sigma and training-label scarcity"),
    Metric("rmse_zero", "lower", "1/m", "RMSE of predicting zero curvature: what learning nothing scores"),
    Metric("rmse_mean", "lower", "1/m", "RMSE of predicting the training labels' mean"),
    Metric("epochs_to_converge", "lower", "epochs", "epochs until the validation loss settles"),
    Metric("best_val_loss", "lower", "1/m^2", "lowest validation MSE"),
    Metric("best_epoch", "lower", "epochs", "the (1-based) epoch of the lowest validation loss"),
    Metric("val_loss_auc", "lower", "", "area under the normalised validation-loss curve"),
    Metric("runtime_s", "lower", "s", "wall time of the job"),
    Metric("fit_s", "lower", "s", "wall time of training (record section `timing`)"),
    Metric("test_frames_per_s", "higher", "frames/s", "test pass throughput at the method's sample count"),
)
# Online conformal intervals (metrics.json `conformal`, bayesdrive.conformal.summary), per target level.
_CONFORMAL = tuple(
    m
    for level in ("68", "95")
    for m in (
        Metric(f"window_min_{level}", "higher", "", f"worst coverage of the {level}% interval over a window"),
        Metric(
            f"window_p05_{level}", "higher", "", f"5th percentile of the {level}% interval's window coverage"
        ),
        Metric(f"half_width_{level}", "lower", "1/m", f"mean half-width of the {level}% conformal interval"),
        Metric(f"width_vs_split_{level}", "lower", "", "mean half-width / the static split interval's"),
        Metric(
            f"width_vs_oracle_{level}", "lower", "", "mean half-width / a static interval fit on the split"
        ),
        Metric(
            f"recovery_frames_{level}", "lower", "frames", "frames from the worst window to covering again"
        ),
        Metric(f"unbounded_{level}", "lower", "", f"fraction of frames whose {level}% interval is unbounded"),
        Metric(f"split_coverage_{level}", "nominal", "", f"coverage of the static split {level}% interval"),
        Metric(
            f"split_window_min_{level}", "higher", "", "worst window coverage of the static split interval"
        ),
        Metric(f"mc_coverage_{level}", "nominal", "", f"coverage of the raw MC (Gaussian) {level}% interval"),
    )
)
# Novelty (metrics.json `ood` and `novelty`, bayesdrive.novelty): per score, the variance's readings too.
NOVELTY_SCORES = ("mahalanobis", "gmm", "knn", "var", "var_two_sided")
_NOVELTY = tuple(
    m
    for score in NOVELTY_SCORES
    for m in (
        Metric(f"auroc_{score}", "higher", "", f"AUROC of {score} separating held-out or other-log frames"),
        Metric(f"false_alarm_{score}", "lower", "", f"familiar test frames with {score}'s p-value <= delta"),
        Metric(f"flags_bad_{score}", "higher", "", f"badly predicted frames with {score}'s p-value <= delta"),
        Metric(f"flagged_{score}", "nominal", "", f"frames with {score}'s p-value <= delta"),
    )
)
METRICS: dict[str, Metric] = {m.name: m for m in (*_ALL, *_CONFORMAL, *_NOVELTY)}


def metric(key: str) -> Metric:
    """The registered metric of a record key such as `test/rmse` or `scarcity/test/density_spearman`."""
    return METRICS[key.rsplit("/", 1)[-1]]


def _view(*keys: str) -> tuple[str, ...]:
    for key in keys:
        metric(key)  # every view names registered metrics only
    return keys


# The views: which metrics each output shows, in its order.
SUMMARY = _view(
    "rmse", "mae", "nll", "mue", "calibration_error", "z_abs", "coverage_95", "spearman", "ause"
)  # fmt: skip
PARTS = _view(
    "aleatoric_var", "epistemic_var", "weight_spread", "multimodal_fraction"
)  # where a method has them
BASELINES = _view("rmse_zero", "rmse_mean")  # record section `baselines`, per split
CONVERGENCE = _view("epochs_to_converge", "best_val_loss", "val_loss_auc")  # record section `convergence`
REPORT = _view("rmse", "nll", "mue", "calibration_error", "coverage_95", "spearman", "ause")
T_CURVE = _view("rmse", "nll", "calibration_error", "mue", "spearman", "ause")  # evaluate's t_curve.csv
T_FIGURE = _view("rmse", "nll", "calibration_error")  # the T curves drawn (evaluate and the sweep report)
COMPARE = _view(
    *(f"test/{m}" for m in ("rmse", "nll", "mue", "mue_median", "calibration_error", "coverage_95")),
    *(f"test/{m}" for m in ("spearman", "ause", "sharpness")),
    "scarcity/test/density_spearman",
    *(f"conformal/test/{m}_95" for m in ("coverage", "window_min", "half_width", "width_vs_oracle")),
    *(f"ood/auroc_{s}" for s in NOVELTY_SCORES),
    *(f"novelty/test/false_alarm_{s}" for s in ("mahalanobis", "gmm", "knn")),
    "val/rmse",
    *(f"convergence/{m}" for m in CONVERGENCE),
    "runtime_s",
    "timing/fit_s",
    "timing/test_frames_per_s",
)
CONFORMAL = _view(  # the console rows of metrics.json `conformal` (per split), at the 95% level
    *(f"{m}_95" for m in ("coverage", "window_min", "half_width", "width_vs_oracle", "split_coverage")),
    "mc_coverage_95",
)
HEATMAP = _view("test/rmse", "test/calibration_error", "convergence/epochs_to_converge")
