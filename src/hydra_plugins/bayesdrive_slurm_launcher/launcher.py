"""SLURM: the submitit launcher behind `hydra/launcher=slurm` (the records name their job: records.py).

A submission that the cluster refuses (a partition that does not exist, more CPUs than a node has) stops
the sweep with one line naming the partition and sbatch's reason, before any job or record exists.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Sequence

from hydra.core.utils import JobReturn
from hydra.errors import CompactHydraException
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher as _SubmititSlurm


class SlurmLauncher(_SubmititSlurm):
    """hydra-submitit-launcher's SLURM launcher; a bad partition or refused submission: one line, exit 1."""

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        self._check_partition()
        try:
            return super().launch(job_overrides, initial_job_idx)
        except Exception as err:
            if "sbatch" not in str(err):
                raise
            raise CompactHydraException(self._refusal(err)) from None

    def _check_partition(self) -> None:
        """A partition the cluster lacks: one line naming it and the ones it has (sbatch names neither)."""
        partition = self.params.get("partition")
        if not partition or shutil.which("sinfo") is None:
            return
        found = subprocess.run(["sinfo", "-h", "-o", "%R"], capture_output=True, text=True, timeout=60)
        known = sorted(set(found.stdout.split()))
        if found.returncode == 0 and partition not in known:
            raise CompactHydraException(
                f"slurm: hydra.launcher.partition={partition} does not exist on this cluster "
                f"(partitions: {', '.join(known) or 'none'})"
            )

    def _refusal(self, err: Exception) -> str:
        lines = [ln.strip() for ln in str(err).splitlines() if "error" in ln.lower()]
        reason = lines[-1] if lines else " ".join(str(err).split())[:300]
        partition = self.params.get("partition") or "(default)"
        return f"slurm: submission refused for hydra.launcher.partition={partition}: {reason}"
