"""Shared control: `python drive.py [ckpt=...] control.kappa=0.5`; sweep: `-m control.kappa=0,1,inf`."""

import sys

import hydra
from omegaconf import DictConfig

from bayesdrive import stopping
from bayesdrive.apps.drive import drive
from bayesdrive.config import exit_on_renamed
from bayesdrive.console import quiet_dependencies
from bayesdrive.errors import InputError

quiet_dependencies()


@hydra.main(version_base="1.3", config_path="conf", config_name="drive")
def main(cfg: DictConfig) -> None:
    stopping.install()
    try:
        drive(cfg)
    except InputError as err:
        sys.exit(f"error: {err}")


if __name__ == "__main__":
    exit_on_renamed(sys.argv[1:])
    stopping.run_app(main, "drive.py")
