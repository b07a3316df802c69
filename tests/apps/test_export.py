"""Exported MC predictors (ONNX, TorchScript): same distribution as the eager sampler; the CLI writes them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import onnxruntime as ort
import pytest
import torch
from omegaconf import OmegaConf

from bayesdrive.apps.export import export, export_checkpoint, export_model
from bayesdrive.config import ExportConfig  # (registers the schemas the composed configs need)
from bayesdrive.errors import ConfigError
from bayesdrive.mc.sampling import mc_samples
from bayesdrive.models.checkpoints import load_predictor
from conftest import compose_config

ROOT = Path(__file__).resolve().parents[2]


def runner(path: Path, fmt: str):
    if fmt == "onnx":
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        return lambda x: [torch.from_numpy(a) for a in session.run(None, {"frames": x.numpy()})]
    scripted = torch.jit.load(str(path))
    return lambda x: [a.detach() for a in scripted(x)]


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
def test_without_dropout_the_export_is_the_network(checkpoint, tmp_path: Path, fmt: str) -> None:
    module = load_predictor(checkpoint("dropout=none"))
    run = runner(export(export_model(module, samples=5), tmp_path / f"m.{fmt}", fmt), fmt)
    x = torch.randn(3, 3, 53, 64)
    mean, var = run(x)
    with torch.no_grad():
        expected = module.net(x) * module.label_scale
    torch.testing.assert_close(mean, expected, rtol=1e-4, atol=1e-7)
    torch.testing.assert_close(var, torch.full((3,), 1e-5), rtol=1e-3, atol=1e-9)


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
@pytest.mark.parametrize("method", ["gaussian_head", "evidential", "mixture"])
def test_a_heads_export_is_its_predictive(checkpoint, tmp_path: Path, fmt: str, method: str) -> None:
    """Without dropout every pass is the same: the file's mean and variance are the head's own."""
    predictor = load_predictor(checkpoint("dropout=none", f"method={method}"))
    predictor.mc.precision = "fp32"
    run = runner(export(export_model(predictor, samples=3), tmp_path / f"m.{fmt}", fmt), fmt)
    x = torch.randn(4, 3, 53, 64, generator=torch.Generator().manual_seed(2))
    mean, var = run(x)
    want_mean, want_var = predictor.predict(x, samples=1)
    torch.testing.assert_close(mean.double(), torch.from_numpy(want_mean), rtol=1e-4, atol=1e-7)
    torch.testing.assert_close(var.double(), torch.from_numpy(want_var), rtol=1e-4, atol=1e-10)
    assert (var > 1e-5).all()  # the head's aleatoric variance, above the fitted tau alone


SLOW = pytest.mark.slow


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
@pytest.mark.parametrize(
    "kind", ["spatial", pytest.param("element", marks=SLOW), pytest.param("gaussian_spatial", marks=SLOW)]
)
def test_export_matches_the_eager_sampler_in_distribution(
    checkpoint, tmp_path: Path, fmt: str, kind: str
) -> None:
    module = load_predictor(checkpoint(f"dropout={kind}"))
    t, runs = 10, 300
    run = runner(export(export_model(module, samples=t), tmp_path / f"m.{fmt}", fmt), fmt)
    x = torch.randn(3, 3, 53, 64, generator=torch.Generator().manual_seed(3))
    out = [run(x) for _ in range(runs)]
    means = torch.stack([o[0] for o in out]).double()
    vars_ = torch.stack([o[1] for o in out]).double() - module.recalibration.tau_inv
    assert means.std(0).min() > 0  # fresh noise on every call
    torch.manual_seed(4)
    eager = (
        mc_samples(module.net, x, 4000, precision="fp32", channels_last=False) * module.label_scale
    ).double()
    se = torch.sqrt(means.var(0) / runs + eager.var(0) / eager.shape[0])
    assert ((means.mean(0) - eager.mean(0)).abs() < 5 * se).all()
    ratio = vars_.mean(0) * t / (t - 1) / eager.var(0)  # population variance of T is biased by (T-1)/T
    # The MC outputs are heavy-tailed: a variance estimate's relative error is sqrt((kurtosis - 1) / n).
    centred = eager - eager.mean(0)
    kurtosis = centred.pow(4).mean(0) / centred.pow(2).mean(0).pow(2)
    rel_se = torch.sqrt((kurtosis - 1) / (runs * (t - 1)) + (kurtosis - 1) / eager.shape[0])
    assert ((ratio - 1).abs() < 4 * rel_se).all(), (ratio, rel_se)


def _export_config(tmp_path: Path, *overrides: str):
    return compose_config(list(overrides), tmp_path / "run", config_name="export")


def test_export_config_writes_a_runnable_onnx_model(checkpoint, tmp_path: Path) -> None:
    out = tmp_path / "car" / "steering.onnx"
    path = export_checkpoint(_export_config(tmp_path, f"ckpt={checkpoint()}", "samples=7", f"output={out}"))
    assert path == out and out.is_file()
    assert not list(out.parent.glob(".*.tmp"))
    mean, var = runner(out, "onnx")(torch.randn(4, 3, 53, 64))
    assert mean.shape == var.shape == (4,) and (var > 0).all()


@pytest.mark.parametrize(
    ("arg", "key"),
    [
        ("format=tflite", "format must be one of onnx, torchscript, got 'tflite'$"),
        ("samples=0", "samples must be >= 1 or null, got 0$"),
        ("opset=99", "opset must be in"),
        ("ckpt=nope.ckpt", "ckpt nope.ckpt"),
    ],
)
def test_bad_export_config_names_the_key_and_writes_nothing(
    checkpoint, tmp_path: Path, arg: str, key: str
) -> None:
    out = tmp_path / "m.onnx"
    cfg = _export_config(tmp_path, f"ckpt={checkpoint()}", arg, f"output={out}")
    with pytest.raises(ConfigError, match=f"^{key}"):
        export_checkpoint(cfg)
    assert not out.exists()


def test_export_composes_its_schema(tmp_path: Path) -> None:
    cfg = _export_config(tmp_path, "ckpt=m.ckpt")
    assert OmegaConf.get_type(cfg) is ExportConfig
    assert (cfg.format, cfg.samples, cfg.opset) == ("onnx", None, 17)


def test_the_range_checks_run_before_the_checkpoint_is_read(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^samples must be >= 1 or null, got 0$"):
        export_checkpoint(_export_config(tmp_path, "ckpt=m.ckpt", "samples=0"))


def test_cli_prints_a_bad_value_as_one_line(tmp_path: Path) -> None:
    """The app prints the message export_checkpoint raises (the tests above) as one line, exit 1."""
    run = [sys.executable, str(ROOT / "export.py"), f"hydra.run.dir={tmp_path / 'run'}", "ckpt=m.ckpt"]
    bad = subprocess.run([*run, "format=tflite"], capture_output=True, text=True, cwd=tmp_path)
    line = "error: format must be one of onnx, torchscript, got 'tflite'"
    assert bad.returncode == 1 and bad.stderr.strip().splitlines() == [line], bad.stderr


@pytest.mark.slow
def test_cli_exports_torchscript_and_fails_cleanly(checkpoint, tmp_path: Path) -> None:
    out = tmp_path / "steering.pt"
    run = [sys.executable, str(ROOT / "export.py"), f"hydra.run.dir={tmp_path / 'run'}", f"output={out}"]
    ok = subprocess.run([*run, f"ckpt={checkpoint()}", "format=torchscript"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    mean, var = runner(out, "torchscript")(torch.randn(2, 3, 53, 64))
    assert mean.shape == (2,)
    out.unlink()
    bad = subprocess.run([*run, f"ckpt={tmp_path / 'nope.ckpt'}"], capture_output=True, text=True)
    assert bad.returncode == 1 and bad.stderr.startswith("error: ckpt") and not out.exists()
