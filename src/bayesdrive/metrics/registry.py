"""Every reported metric once: its name, readable label, which way is better, its unit, and the views
that show it.

The console summary, the sweep comparison, the W&B report, the heat maps and evaluate's T curves (CSV and
figures) all take their metric lists from here, so adding a metric (or a later uncertainty method's own)
is one entry. Names are those of `split_metrics` (per split), `baseline_rmse`, `convergence_summary` and
the job record; reports show `label(key)` ("test RMSE (1/m)"), the CSVs keep the keys.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    name: str
    label: str  # what a reader sees: "RMSE", "epochs to converge"
    better: str  # lower | higher | nominal (a coverage: nearest its level)
    unit: str  # "" for unitless
    doc: str


_ALL = (
    Metric("rmse", "RMSE", "lower", "1/m", "root mean squared error of the predictive mean"),
    Metric("mae", "MAE", "lower", "1/m", "mean absolute error of the predictive mean"),
    Metric("nll", "NLL", "lower", "", "mean Gaussian negative log-likelihood"),
    Metric(
        "mue",
        "mean uncertainty error",
        "lower",
        "m",
        "mean uncertainty error mean(|y - mu| / Var) (the paper's)",
    ),
    Metric("mue_median", "median uncertainty error", "lower", "m", "median of |y - mu| / Var"),
    Metric(
        "calibration_error",
        "calibration error",
        "lower",
        "",
        "mean |expected - observed| quantile coverage, 20 levels",
    ),
    Metric("z_abs", "mean |z|", "nominal", "", "mean |z|; 0.798 for a calibrated Gaussian"),
    Metric("z_sq", "mean z^2", "nominal", "", "mean z^2; 1 for a calibrated Gaussian"),
    Metric("coverage_68", "68% coverage", "nominal", "", "fraction inside the central 68% interval"),
    Metric("coverage_95", "95% coverage", "nominal", "", "fraction inside the central 95% interval"),
    Metric(
        "spearman", "Spearman of |error| and sigma", "higher", "", "rank correlation of |error| and sigma"
    ),
    Metric("ause", "AUSE", "lower", "1/m", "area under the sparsification error"),
    Metric("sharpness", "sharpness", "lower", "1/m", "sqrt(mean Var): how narrow the predictive is"),
    Metric(
        "aleatoric_var",
        "aleatoric variance",
        "lower",
        "1/m^2",
        "mean aleatoric (noise) variance, where the method has one",
    ),
    Metric(
        "epistemic_var",
        "epistemic variance",
        "lower",
        "1/m^2",
        "mean epistemic (model) variance, where the method has one",
    ),
    Metric(
        "weight_spread",
        "mixture-weight spread",
        "lower",
        "",
        "mixture weights' mean standard deviation over the T passes",
    ),
    Metric(
        "multimodal_fraction",
        "multimodal fraction",
        "nominal",
        "",
        "frames with 2 heavy mixture components apart by > sigma_i + sigma_j",
    ),
    Metric(  # < 0: more variance where the training labels are scarce
        "density_spearman",
        "Spearman of variance and label density",
        "lower",
        "",
        "rank correlation of the variance and the training-label density at the frame's label",
    ),
    Metric(
        "rmse_zero",
        "RMSE of predicting zero",
        "lower",
        "1/m",
        "RMSE of predicting zero curvature: what learning nothing scores",
    ),
    Metric(
        "rmse_mean",
        "RMSE of predicting the mean",
        "lower",
        "1/m",
        "RMSE of predicting the training labels' mean",
    ),
    Metric(
        "epochs_to_converge",
        "epochs to converge",
        "lower",
        "epochs",
        "epochs until the validation loss settles",
    ),
    Metric("best_val_loss", "best validation loss", "lower", "1/m^2", "lowest validation MSE"),
    Metric(
        "best_epoch", "best epoch", "lower", "epochs", "the (1-based) epoch of the lowest validation loss"
    ),
    Metric(
        "val_loss_auc",
        "area under the validation-loss curve",
        "lower",
        "",
        "area under the normalised validation-loss curve",
    ),
    Metric("runtime_s", "job wall time", "lower", "s", "wall time of the job"),
    Metric("fit_s", "training time", "lower", "s", "wall time of training (record section `timing`)"),
    Metric(
        "test_frames_per_s",
        "test throughput",
        "higher",
        "frames/s",
        "test pass throughput at the method's sample count",
    ),
)
# Online conformal intervals (metrics.json `conformal`, bayesdrive.conformal.summary), per target level.
_CONFORMAL = tuple(
    m
    for level in ("68", "95")
    for m in (
        Metric(
            f"window_min_{level}",
            f"worst-window coverage, {level}%",
            "higher",
            "",
            f"worst coverage of the {level}% interval over a window",
        ),
        Metric(
            f"window_p05_{level}",
            f"5th-percentile window coverage, {level}%",
            "higher",
            "",
            f"5th percentile of the {level}% interval's window coverage",
        ),
        Metric(
            f"half_width_{level}",
            f"{level}% half-width",
            "lower",
            "1/m",
            f"mean half-width of the {level}% conformal interval",
        ),
        Metric(
            f"width_vs_split_{level}",
            f"{level}% width / the split interval's",
            "lower",
            "",
            "mean half-width / the static split interval's",
        ),
        Metric(
            f"width_vs_oracle_{level}",
            f"{level}% width / the oracle interval's",
            "lower",
            "",
            "mean half-width / a static interval fit on the split",
        ),
        Metric(
            f"recovery_frames_{level}",
            f"{level}% recovery",
            "lower",
            "frames",
            "frames from the worst window to covering again",
        ),
        Metric(
            f"unbounded_{level}",
            f"{level}% unbounded share",
            "lower",
            "",
            f"fraction of frames whose {level}% interval is unbounded",
        ),
        Metric(
            f"split_coverage_{level}",
            f"{level}% split-interval coverage",
            "nominal",
            "",
            f"coverage of the static split {level}% interval",
        ),
        Metric(
            f"split_window_min_{level}",
            f"{level}% split-interval worst window",
            "higher",
            "",
            "worst window coverage of the static split interval",
        ),
        Metric(
            f"mc_coverage_{level}",
            f"{level}% MC-interval coverage",
            "nominal",
            "",
            f"coverage of the raw MC (Gaussian) {level}% interval",
        ),
    )
)
# Novelty (metrics.json `ood` and `novelty`, bayesdrive.novelty): per score, the variance's readings too.
_KIND_LABELS = {"mahalanobis": "Mahalanobis distance", "gmm": "GMM density", "knn": "k-NN distance"}
_GROUP_LABELS = {"": "", "_conditions": " (conditions layers)", "_scenery": " (scenery layers)"}
FEATURE_SCORES = tuple(kind + group for kind in _KIND_LABELS for group in _GROUP_LABELS)
NOVELTY_SCORES = (*FEATURE_SCORES, "var", "var_two_sided")
SCORE_LABELS = {
    kind + group: label + suffix
    for kind, label in _KIND_LABELS.items()
    for group, suffix in _GROUP_LABELS.items()
} | {"var": "variance", "var_two_sided": "two-sided variance"}
_NOVELTY = tuple(
    m
    for score in NOVELTY_SCORES
    for m in (
        Metric(
            f"auroc_{score}",
            f"AUROC of the {SCORE_LABELS[score]}",
            "higher",
            "",
            f"AUROC of {score} separating held-out or other-log frames",
        ),
        Metric(
            f"false_alarm_{score}",
            f"false alarms of the {SCORE_LABELS[score]}",
            "lower",
            "",
            f"familiar test frames with {score}'s p-value <= delta",
        ),
        Metric(
            f"flags_bad_{score}",
            f"bad frames the {SCORE_LABELS[score]} flags",
            "higher",
            "",
            f"badly predicted frames with {score}'s p-value <= delta",
        ),
        Metric(
            f"flagged_{score}",
            f"frames the {SCORE_LABELS[score]} flags",
            "nominal",
            "",
            f"frames with {score}'s p-value <= delta",
        ),
    )
)
METRICS: dict[str, Metric] = {m.name: m for m in (*_ALL, *_CONFORMAL, *_NOVELTY)}
# The words a record key's sections add before the metric's label (`test/rmse` -> "test RMSE"); sections
# such as convergence, timing or scarcity add nothing the label does not say.
SECTION_WORDS = {
    "train": "train",
    "val": "validation",
    "test": "test",
    "conformal": "conformal",
    "ood": "OOD",
}
BETTER_WORDS = {"lower": "lower is better", "higher": "higher is better", "nominal": "nearest its level"}


def metric(key: str) -> Metric:
    """The registered metric of a record key such as `test/rmse` or `scarcity/test/density_spearman`."""
    return METRICS[key.rsplit("/", 1)[-1]]


def label(key: str, with_unit: bool = True) -> str:
    """What a report shows for a record key: `test/rmse` -> "test RMSE (1/m)"; an unregistered key (a
    `--metrics` name of the user's) as it is."""
    found = METRICS.get(key.rsplit("/", 1)[-1])
    if found is None:
        return key
    words = [SECTION_WORDS[part] for part in key.split("/")[:-1] if part in SECTION_WORDS]
    text = " ".join([*words, found.label])
    return f"{text} ({found.unit})" if with_unit and found.unit else text


def direction(key: str) -> str:
    """Which way is better for a record key's metric, in words; "" for an unregistered one."""
    found = METRICS.get(key.rsplit("/", 1)[-1])
    return BETTER_WORDS[found.better] if found else ""


def unit(key: str) -> str:
    """The unit of a record key's metric; "" for a unitless or unregistered one."""
    found = METRICS.get(key.rsplit("/", 1)[-1])
    return found.unit if found else ""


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
    *(f"novelty/test/false_alarm_{s}" for s in FEATURE_SCORES),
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
