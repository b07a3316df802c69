"""Evaluate checkpoints over T and kappa, no retraining: `python evaluate.py ckpt=<ckpt, job or sweep dir>`.

`python evaluate.py -m +sweep=mc_samples ckpt=...` runs one job per T; all reuse one cached MC draw.
"""

import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

from bayesdrive import stopping
from bayesdrive.apps.evaluate import evaluate, write_outputs
from bayesdrive.config import exit_on_renamed
from bayesdrive.console import quiet_dependencies
from bayesdrive.errors import InputError

quiet_dependencies()


@hydra.main(version_base="1.3", config_path="conf", config_name="evaluate")
def main(cfg: DictConfig) -> float | None:
    stopping.install()
    out = Path(cfg.paths.output_dir)
    try:
        with stopping.recording(cfg, out / "evaluation.json", "evaluate.py"):
            record = evaluate(cfg)
            write_outputs(record, out)
    except InputError as err:
        sys.exit(f"error: {err}")
    rmse = [c["t"]["metrics"]["rmse"][-1] for c in record["checkpoints"]]
    ood = [c["ood"] for c in record["checkpoints"] if c["ood"] and c["ood"]["auroc_var"] is not None]
    scores = [k.removeprefix("auroc_") for k in (ood[0] if ood else {}) if k.startswith("auroc_")]
    novelty = "".join(
        f"; {score} OOD AUROC " + ", ".join(f"{o['auroc_' + score]:.3f}" for o in ood) for score in scores
    )
    print(
        f"evaluated {len(rmse)} checkpoint(s) on {cfg.split} with T = {cfg.mc.samples}: "
        f"rmse {', '.join(f'{r:.4g}' for r in rmse)}{novelty}; wrote {cfg.paths.output_dir}/evaluation.json"
    )
    return float(sum(rmse) / len(rmse))


if __name__ == "__main__":
    exit_on_renamed(sys.argv[1:])
    stopping.run_app(main, "evaluate.py")
