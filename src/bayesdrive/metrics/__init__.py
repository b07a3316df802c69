from bayesdrive.metrics.convergence import convergence_summary
from bayesdrive.metrics.uncertainty import baseline_rmse, split_curves, split_metrics

__all__ = ["baseline_rmse", "convergence_summary", "split_curves", "split_metrics"]
