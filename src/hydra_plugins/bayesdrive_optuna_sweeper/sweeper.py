"""`OptunaSweeper`: Hydra's entry to the search loop in `bayesdrive.search.sweep` (imported lazily)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.core.plugins import Plugins
from hydra.errors import CompactHydraException
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf

from hydra_plugins.bayesdrive_optuna_sweeper.config import OptunaSweeperConf


class OptunaSweeper(Sweeper):
    def __init__(self, **settings: Any) -> None:
        self.settings = OmegaConf.merge(OmegaConf.structured(OptunaSweeperConf), settings)
        self.hydra_context: HydraContext | None = None
        self.config: DictConfig | None = None
        self.launcher = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.hydra_context = hydra_context
        self.config = config
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config
        )

    def sweep(self, arguments: list[str]) -> Any:
        from bayesdrive.search.storage import StorageError
        from bayesdrive.search.sweep import OptunaSearch

        assert self.config is not None
        sweep_dir = Path(self.config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        try:
            return OptunaSearch(self.settings, self).run(arguments, sweep_dir)
        except StorageError as err:  # one line naming the URL (password masked); no trial was created
            raise CompactHydraException(str(err)) from None
