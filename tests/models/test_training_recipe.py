"""The recipe's moving parts: curriculum in steps, per-step schedule, precision, the bar, recalibration."""

import math

import lightning.pytorch as pl
import numpy as np
import pytest
import torch

from bayesdrive.apps.train import train, trainer_precision
from bayesdrive.mc.dropout import stochastic_layers
from bayesdrive.mc.sampling import cpu_has_bf16_units, resolve_precision
from bayesdrive.models.checkpoints import load_module
from bayesdrive.models.schedules import warmup_cosine


class Probe(pl.Callback):
    """Per training batch: (step, warm-up scale of the first noise layer, the progress bar's values)."""

    def __init__(self) -> None:
        self.seen: list[tuple[int, float, dict]] = []
        self.lrs: list[float] = []  # the learning rate each optimiser step runs with

    def on_train_batch_start(self, trainer, module, batch, batch_idx) -> None:
        self.lrs.append(trainer.optimizers[0].param_groups[0]["lr"])

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        warmup = stochastic_layers(module.net)[0].warmup
        self.seen.append((trainer.global_step - 1, warmup, dict(trainer.progress_bar_metrics)))


@pytest.fixture
def probe(monkeypatch) -> Probe:
    """A Probe added to every Trainer the job builds."""
    probe, real = Probe(), pl.Trainer.__init__

    def init(self, *args, callbacks=(), **kwargs) -> None:
        real(self, *args, callbacks=[*callbacks, probe], **kwargs)

    monkeypatch.setattr(pl.Trainer, "__init__", init)
    return probe


def test_dropout_curriculum_counts_optimiser_steps(make_config, probe) -> None:
    train(make_config("dropout.warmup_steps=8", "trainer.max_epochs=6", "data.batch_size=8"))
    assert len(probe.seen) >= 12
    for step, scale, _ in probe.seen:
        assert scale == pytest.approx(min(1.0, max(0.0, 2.0 * step / 8 - 1.0))), step


def test_warmup_cosine_rises_then_decays_to_its_floor() -> None:
    opt = torch.optim.SGD([torch.zeros(1, requires_grad=True)], lr=1.0)
    sched = warmup_cosine(opt, total_steps=100, warmup=0.1, final=0.05)
    lrs = []
    for _ in range(100):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert lrs[0] == pytest.approx(0.1) and lrs[9] == pytest.approx(1.0)
    assert np.all(np.diff(lrs[:10]) > 0) and np.all(np.diff(lrs[10:]) <= 1e-12)
    assert lrs[-1] == pytest.approx(0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * 89 / 90)))


def test_one_cycle_rises_to_max_lr_then_anneals_below_the_start(make_config, probe) -> None:
    train(make_config("model/scheduler=one_cycle", "trainer.max_epochs=4", "data.batch_size=8"))
    lrs = np.asarray(probe.lrs)
    peak = int(np.argmax(lrs))
    assert lrs[0] == pytest.approx(0.003 / 25) and lrs[peak] == pytest.approx(0.003, rel=0.01)
    assert 0 < peak < len(lrs) - 1 and np.all(np.diff(lrs[: peak + 1]) > 0)
    assert np.all(np.diff(lrs[peak:]) < 0) and lrs[-1] < lrs[0] / 10


def test_auto_precision_follows_the_hardware_and_explicit_values_pass() -> None:
    bf16 = resolve_precision("auto", torch.device("cpu")) == torch.bfloat16
    assert trainer_precision("auto", "cpu") == ("bf16-mixed" if bf16 else "32-true")
    assert trainer_precision("32-true", "cpu") == "32-true"
    assert trainer_precision("16-mixed", "gpu") == "16-mixed"


@pytest.mark.parametrize(
    ("flags", "bf16"),
    [
        ("avx512f avx512bw avx512_vnni", False),
        ("avx512f avx512_bf16", True),
        ("avx2 amx_bf16 amx_tile", True),
    ],
)
def test_auto_picks_bf16_only_on_cpus_with_bf16_units(tmp_path, flags: str, bf16: bool) -> None:
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text(f"processor\t: 0\nflags\t\t: fpu sse2 {flags}\n")
    assert cpu_has_bf16_units(str(cpuinfo)) is bf16  # AVX-512 alone emulates bf16: slower than fp32


def test_progress_bar_shows_the_scaled_loss(make_config, probe) -> None:
    train(make_config())
    bar = probe.seen[-1][2]
    assert "train/loss" not in bar and 1e-3 < bar["loss"] < 1e3


def test_recalibrations_side_by_side_and_the_chosen_one_in_the_checkpoint(make_config, tmp_path) -> None:
    record = train(
        make_config("callbacks=model_checkpoint", "mc.recalibration=scale", "trainer.max_epochs=2")
    )
    section = record["recalibration"]
    assert section["kind"] == "scale" and set(section["by_kind"]) == {"none", "tau", "scale", "isotonic"}
    assert record["test"]["coverage_95"] == section["by_kind"]["scale"]["test"]["coverage_95"]
    scale = section["by_kind"]["scale"]["params"]["var_scale"]
    assert record["test"]["sharpness"] == pytest.approx(
        math.sqrt(scale) * section["by_kind"]["none"]["test"]["sharpness"], rel=1e-6
    )
    module = load_module(record["checkpoint"])
    assert module.recalibration.kind == "scale" and module.recalibration.var_scale == pytest.approx(scale)
