"""Planted faults: does the fast suite catch a small bug in a central function?

Each mutation replaces one piece of source text in a copy of a commit's tree (src, tests, conf, the apps;
the checkout itself is never touched), runs `pytest -x -m "not slow"` there and records the first failing
test: a caught mutation needs only one. Prints the table mutation -> caught by (or MISSED).

    python scripts/planted_faults.py                       # the central mutations against `make test`
    python scripts/planted_faults.py --only p_value share  # some of them
    python scripts/planted_faults.py --learning --tests "tests/methods -m slow -k beats"  # the learning bugs
    ... --deselect TEST_ID       # a test that fails on the unmutated tree too (it would catch everything)
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPIED = (
    "src",
    "tests",
    "conf",
    "scripts",
    "benchmarks",
    "train.py",
    "evaluate.py",
    "drive.py",
    "export.py",
    "pyproject.toml",
)


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # under src/bayesdrive
    old: str
    new: str
    first: str  # the tests to run first (the whole fast suite follows)


# fmt: off
MUTATIONS = [
    Mutation("mc_variance", "moments.py", "samples.var(0, unbiased=False)", "samples.var(0, unbiased=True)",
             "tests/mc"),
    Mutation("mc_mean", "moments.py", "return samples.mean(0), samples.var(0, unbiased=False)",
             "return samples.median(0).values, samples.var(0, unbiased=False)", "tests/mc"),
    Mutation("recalibration", "metrics/recalibration.py", "return var_scale * var + tau_inv",
             "return var_scale * var + 0.5 * tau_inv", "tests/metrics"),
    Mutation("aci_update", "conformal/online.py",
             "self.alpha_t += self.gamma * (self.alpha - float(score > threshold))",
             "self.alpha_t -= self.gamma * (self.alpha - float(score > threshold))", "tests/conformal"),
    Mutation("p_value", "novelty/scorer.py", "return (1.0 + above) / (len(ref) + 1.0)",
             "return above / (len(ref) + 1.0)", "tests/novelty"),
    Mutation("share", "control/blend.py", "    return np.clip(kappa * var, 0.0, 1.0)",
             "    return np.clip(0.5 * kappa * var, 0.0, 1.0)", "tests/control"),
    Mutation("split", "data/splits.py", "order = rng.permutation(len(sizes))",
             "order = np.arange(len(sizes))", "tests/data/test_splits_leakage.py"),
    Mutation("label", "data/vehicle.py", "np.asarray(theta_rad, dtype=np.float64) / self.steering_ratio",
             "np.asarray(theta_rad, dtype=np.float64) * self.steering_ratio", "tests/data"),
    Mutation("paired_t", "analysis/stats.py", "stats.ttest_1samp(d, 0.0)",
             "stats.ttest_1samp(np.abs(d), 0.0)", "tests/analysis"),
    Mutation("checkpoint_loader", "models/checkpoints.py", "    module.on_load_checkpoint(state)\n    return",
             "    return", "tests/models"),
    Mutation("stop", "stopping.py", "if _state.requested is not None and not _distributed():",
             "if _state.requested is not None and _distributed():", "tests/test_stopping.py"),
]
# The bugs a learning test must catch (run with --learning and that test's selection).
LEARNING = [
    Mutation("labels_shuffled", "data/datamodule.py",
             "labels = np.asarray(self.frames.labels[index], dtype=np.float32)",
             "labels = np.random.default_rng(0).permutation(np.asarray(self.frames.labels))[index]", ""),
    Mutation("dropout_on_at_eval", "mc/dropout.py", "        else:\n            return x\n",
             "        else:\n            keep = self.keep_prob\n", ""),
    Mutation("loss_sign_flipped", "methods/mc_dropout.py", "return F.mse_loss(out, y)",
             "return -F.mse_loss(out, y)", ""),
]
# fmt: on


def planted(tree: Path, mutation: Mutation) -> None:
    path = tree / "src" / "bayesdrive" / mutation.path
    text = path.read_text()
    if (n := text.count(mutation.old)) != 1:
        sys.exit(f"error: {mutation.name}: {mutation.path} holds {n} copies of the text to replace")
    path.write_text(text.replace(mutation.old, mutation.new))


def copy_tree(dest: Path, revision: str) -> None:
    """The committed tree at `revision`: not the checkout's uncommitted edits, never the checkout itself."""
    archive = subprocess.run(["git", "archive", revision, *COPIED], cwd=ROOT, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)


def first_failure(output: str) -> str | None:
    match = re.search(r"^(?:FAILED|ERROR) (\S+)", output, re.MULTILINE)
    return match.group(1) if match else None


def run_suite(tree: Path, mutation: Mutation, tests: list[str], deselect: list[str]) -> tuple[str, float]:
    """The first failing test: of the mutation's own tests, else of `tests`; MISSED if none fails."""
    env = os.environ | {"PYTHONPATH": str(tree / "src"), "OMP_NUM_THREADS": "1"}
    skip = [arg for test in deselect for arg in ("--deselect", test)]
    pytest = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *skip]
    t0 = time.monotonic()
    for selection in ([*tests[:-1], mutation.first] if mutation.first else None, tests):
        if selection is None:
            continue
        done = subprocess.run([*pytest, *selection], cwd=tree, env=env, capture_output=True, text=True)
        if done.returncode != 0 and (caught := first_failure(done.stdout)):
            return caught, time.monotonic() - t0
    return "MISSED", time.monotonic() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="mutation names")
    parser.add_argument("--learning", action="store_true", help="the learning bugs instead")
    parser.add_argument("--tests", default='-m "not slow" tests', help="pytest's selection")
    parser.add_argument("--revision", default="HEAD", help="the commit whose tree is mutated")
    parser.add_argument("--deselect", action="append", default=[], help="a test id to leave out")
    args = parser.parse_args()
    chosen = [m for m in (LEARNING if args.learning else MUTATIONS) if not args.only or m.name in args.only]
    print(f"machine: {os.cpu_count()} cores; load at start {os.getloadavg()[0]:.1f}")
    print(f"{'mutation':<20} {'s':>6}  caught by")
    for mutation in chosen:
        with tempfile.TemporaryDirectory(prefix="planted-") as tmp:
            tree = Path(tmp)
            copy_tree(tree, args.revision)
            planted(tree, mutation)
            caught, seconds = run_suite(tree, mutation, shlex.split(args.tests), args.deselect)
        print(f"{mutation.name:<20} {seconds:>6.0f}  {caught}", flush=True)
    print(f"load at end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
