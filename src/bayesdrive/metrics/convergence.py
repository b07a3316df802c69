"""How fast a run converged, judged from its per-epoch validation loss."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

CONVERGED_WITHIN = 0.05


def convergence_summary(val_loss: Sequence[float], reference_loss: float) -> dict[str, float | int | None]:
    """Best val loss, the first epoch (1-based) within 5% of it, and the normalised area under the curve.

    The area is the mean over epochs of val_loss / reference_loss, where the reference is the loss of
    predicting zero on the validation split: 1 means nothing was learned, lower means faster or better.
    """
    losses = np.asarray(val_loss, dtype=np.float64)
    if losses.size == 0 or not np.all(np.isfinite(losses)):
        return {"best_val_loss": None, "best_epoch": None, "epochs_to_converge": None, "val_loss_auc": None}
    best = float(losses.min())
    within = np.flatnonzero(losses <= best * (1 + CONVERGED_WITHIN) + 1e-15)
    return {
        "best_val_loss": best,
        "best_epoch": int(losses.argmin()) + 1,
        "epochs_to_converge": int(within[0]) + 1,
        "val_loss_auc": float(np.mean(losses / reference_loss)) if reference_loss > 0 else None,
    }
