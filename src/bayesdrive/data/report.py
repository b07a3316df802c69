"""The data sections of a job record: metrics per condition tag, the held-out-condition check, and the
variance against the training-label density."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bayesdrive.metrics.conditions import condition_metrics, ood_summary
from bayesdrive.metrics.scarcity import scarcity_summary


def data_sections(
    datamodule: Any, results: dict[str, dict[str, Any]], output_dir: Path | None, loggers: list[Any] = ()
) -> dict[str, Any]:
    """`data` (split counts), `conditions` ({split: {condition: metrics}}), `ood` and `scarcity`
    ({split: scarcity_summary}) for metrics.json.

    Writes the run's `data/` report when `output_dir` is given, and logs `<split>/<condition>/<metric>`.
    """
    frames = getattr(datamodule, "frames", None)
    if frames is None:
        return {}
    out: dict[str, Any] = {"data": datamodule.write_report(output_dir)} if output_dir is not None else {}
    conditions = {
        split: condition_metrics(r["arrays"], frames.tags) for split, r in results.items() if frames.tags
    }
    if conditions:
        out["conditions"] = conditions
        flat = {
            f"{split}/{c}/{k}": float(v)
            for split, by in conditions.items()
            for c, m in by.items()
            for k, v in m.items()
            if v is not None and k != "n"
        }
        for lg in loggers:
            lg.log_metrics(flat)
            lg.save()
    if results:
        train_labels = np.asarray(frames.labels)[frames.indices("train")]
        out["scarcity"] = {split: scarcity_summary(train_labels, r["arrays"]) for split, r in results.items()}
    heldout = getattr(datamodule, "heldout", None)
    if heldout is not None and heldout.any() and "test" in results:
        out["ood"] = {"holdout": datamodule.holdout} | ood_summary(results["test"]["arrays"], heldout)
    return out
