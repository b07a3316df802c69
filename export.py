"""Export a trained checkpoint's MC-dropout predictor: `python export.py ckpt=<file> format=onnx|torchscript`.

The written model maps frames (B, 3, H, W) in [-1, 1] to (mean, var) in 1/m with the T passes inside.
"""

import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

from bayesdrive import stopping
from bayesdrive.apps.export import export_checkpoint
from bayesdrive.errors import InputError


@hydra.main(version_base="1.3", config_path="conf", config_name="export")
def main(cfg: DictConfig) -> None:
    stopping.install()
    try:
        with stopping.recording(cfg, Path(cfg.paths.output_dir) / "metrics.json", "export.py"):
            path = export_checkpoint(cfg)
    except InputError as err:
        sys.exit(f"error: {err}")
    print(f"wrote {path} ({cfg.format}; frames (B, C, H, W) in [-1, 1] -> mean, var in 1/m)")


if __name__ == "__main__":
    stopping.run_app(main, "export.py")
