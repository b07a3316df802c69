"""evaluate.py's throughput beside the sampler's own: seconds per stage of one checkpoint's evaluation, and
its frames/s against the sampler alone at the same T, on the same machine in the same run.

    python benchmarks/bench_evaluate.py --ckpt RUN --samples 20            # the checkpoint's own test split
    python benchmarks/bench_evaluate.py --ckpt RUN --samples 20 data=udacity_ch2 data.root=DIR split=all

Other arguments are evaluate.py overrides (mc.precision=bf16, mc.block=50, ...). The evaluation runs once
with mc.cache=false (so it draws) and writes its files to a temporary folder; then the sampler alone is
timed in interleaved rounds on the first `--frames` frames of the split: evaluate's settings as one call
of T passes and as evaluate's seeded blocks, and the sampler's default path (`SamplerConfig()`) both ways.
Prints; asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from bench_mc import cpu_name, interleaved
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

import bayesdrive.apps.evaluate as evaluation
import bayesdrive.config  # noqa: F401  (registers the config schema)
from bayesdrive.apps.evaluate import draws
from bayesdrive.mc.sampling import SamplerConfig, resolve_algorithm, resolve_precision
from bayesdrive.models.checkpoints import find_checkpoints, load_module
from bayesdrive.models.predictor import Predictor
from bayesdrive.seeding import derived_seed

ROOT = Path(__file__).resolve().parents[1]
# evaluate_checkpoint's stages, by the names it calls them through (exclusive seconds: nested calls apart)
STAGES = {
    "load_module": "load checkpoint",
    "build_datamodule": "data modules",
    "check_frames_feed": "check frames feed",
    "cached_draw": "MC draw",
    "human_commands": "simulated human",
    "prefix_metrics": "T curve",
    "kappa_curve": "kappa curve",
    "frame_predictions": "intervals",
    "checkpoint_scorer": "novelty fit",
    "split_columns": "novelty scores",
    "other_logs_ood": "OOD summary",
    "heldout_ood": "OOD summary",
    "own_heldout": "data modules",
    "alarms": "novelty alarms",
}


def config(overrides: list[str], output_dir: Path) -> DictConfig:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("evaluate", overrides=overrides, return_hydra_config=True)
    HydraConfig().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.output_dir = str(output_dir)
        del cfg.hydra
    return cfg


class Stages:
    """Exclusive wall seconds per stage (a stage's nested stages counted apart) and frames per draw."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.frames: dict[str, int] = {}
        self.loaders: dict[str, Any] = {}
        self._inner: list[float] = []

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            self._inner.append(0.0)
            t0 = time.perf_counter()
            out = fn(*args, **kwargs)
            took = time.perf_counter() - t0
            label = STAGES[name]
            if name == "cached_draw":
                label = f"MC draw of {args[4]}"
                self.frames[args[4]] = len(out.index)
            self.seconds[label] = self.seconds.get(label, 0.0) + took - self._inner.pop()
            if self._inner:
                self._inner[-1] += took
            return out

        return timed

    def keep_loader(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        """draw_blocks, keeping each split's loader and block for the sampler-alone rounds."""

        def kept(predictor: Predictor, loader: Any, blocks: range, block: int, seed: int, split: str) -> Any:
            self.loaders.setdefault(split, (loader, block))
            return fn(predictor, loader, blocks, block, seed, split)

        return kept


def run_evaluation(cfg: DictConfig, out: Path) -> tuple[Stages, float]:
    """One evaluation with every stage timed; (the stages, total seconds with the outputs written)."""
    stages = Stages()
    originals = {name: getattr(evaluation, name) for name in STAGES}
    real_blocks = draws.draw_blocks
    for name, fn in originals.items():
        setattr(evaluation, name, stages.wrap(name, fn))
    draws.draw_blocks = stages.keep_loader(real_blocks)
    try:
        t0 = time.perf_counter()
        record = evaluation.evaluate(cfg)
        t1 = time.perf_counter()
        evaluation.write_outputs(record, out)
        stages.seconds["outputs"] = time.perf_counter() - t1
        total = time.perf_counter() - t0
    finally:
        for name, fn in originals.items():
            setattr(evaluation, name, fn)
        draws.draw_blocks = real_blocks
    stages.seconds["rest"] = total - sum(stages.seconds.values())
    return stages, total


def sampler_rates(cfg: DictConfig, x: torch.Tensor, block: int, rounds: int) -> dict[str, float]:
    """frames/s of the sampler alone on `x`: evaluate's settings and the default path, T in one call and
    in evaluate's seeded blocks."""
    samples = int(cfg.mc.samples)
    module = load_module(find_checkpoints(cfg.ckpt)[0])
    own = {k: v for k, v in cfg.mc.items() if k in SamplerConfig.__dataclass_fields__}
    chosen = {"evaluate's": SamplerConfig(**own), "default": SamplerConfig(samples=samples)}
    fns: dict[str, Callable[[], object]] = {}
    for name, mc in chosen.items():
        predictor = module.predictor_with(mc)
        dtype = resolve_precision(mc.precision, x.device)
        precision = {torch.bfloat16: "bf16", torch.float16: "fp16"}.get(dtype, "fp32")  # type: ignore[arg-type]
        algorithm = resolve_algorithm(mc.algorithm, module.net)
        label = f"{name} ({algorithm} {precision}{' cl' if mc.channels_last else ''})"
        fns[f"sampler {label}, one call"] = lambda p=predictor: p.outputs(x, samples)
        fns[f"sampler {label}, blocks of {block}"] = lambda p=predictor: blocks(p, x, samples, block)
    times, _ = interleaved(fns, x.device, rounds, warmup=True)
    return {name: len(x) / statistics.median(t) for name, t in times.items()}


def blocks(predictor: Predictor, x: torch.Tensor, samples: int, block: int) -> None:
    for b in range(-(-samples // block)):
        torch.manual_seed(derived_seed(0, "evaluate", "bench", 0, b))
        predictor.outputs(x, block)


def report(stages: Stages, total: float, rates: dict[str, float], samples: int) -> None:
    frames = sum(stages.frames.values())
    print(f"\n{'stage':34s} {'seconds':>8s} {'share':>6s}")
    for name, seconds in sorted(stages.seconds.items(), key=lambda kv: -kv[1]):
        print(f"{name:34s} {seconds:8.2f} {100 * seconds / total:5.1f}%")
    print(f"{'total':34s} {total:8.2f}\n")
    draw_s = sum(stages.seconds[f"MC draw of {s}"] for s in stages.frames)
    drawn = ", ".join(f"{n} of {s}" for s, n in stages.frames.items())
    print(f"frames/s at T = {samples} ({frames} frames drawn: {drawn})")
    print(f"{'evaluate, whole':50s} {frames / total:8.2f}")
    print(f"{'evaluate, its MC draws':50s} {frames / draw_s:8.2f}")
    for name, rate in rates.items():
        print(f"{name:50s} {rate:8.2f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ckpt", required=True, help="a .ckpt, a training job dir or a sweep dir (its first)")
    p.add_argument("--samples", type=int, default=20, help="T (mc.samples)")
    p.add_argument("--frames", type=int, default=20, help="frames of the split the sampler alone is timed on")
    p.add_argument("--repeats", type=int, default=3, help="interleaved rounds of the sampler alone (median)")
    args, overrides = p.parse_known_args(argv)
    print(
        f"machine: {cpu_name()}; torch {torch.__version__}; threads {torch.get_num_threads()}; "
        f"loadavg at start {os.getloadavg()}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        base = [f"ckpt={args.ckpt}", f"mc.samples={args.samples}", "mc.cache=false"]
        cfg = config([*base, *overrides], Path(tmp))
        stages, total = run_evaluation(cfg, Path(tmp) / "out")
    loader, block = stages.loaders[str(cfg.split)]
    x = next(iter(loader))[0][: args.frames]
    rates = sampler_rates(cfg, x, block, args.repeats)
    report(stages, total, rates, args.samples)
    print(f"\nloadavg at end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
