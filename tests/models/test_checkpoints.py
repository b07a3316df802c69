import torch

from bayesdrive.apps.train import train
from bayesdrive.models.checkpoints import checkpoint_config, load_module


def test_a_checkpoint_rebuilds_the_trained_module(make_config, tmp_path) -> None:
    record = train(make_config("callbacks=model_checkpoint", "dropout=element", "mc.recalibration=tau"))
    ckpt = tmp_path / "checkpoints" / "last.ckpt"
    assert checkpoint_config(ckpt)["dropout"]["kind"] == "element"
    module = load_module(ckpt)
    state = torch.load(ckpt, map_location="cpu", weights_only=True)["state_dict"]
    assert all(torch.equal(module.state_dict()[k], v) for k, v in state.items())
    assert module.history["val_loss"] == record["convergence"]["val_loss"]
    assert not module.training


def test_a_checkpoint_saved_under_the_old_names_loads(make_config, tmp_path) -> None:
    """Before `mc.algorithm` and the recalibration's `kind`, a checkpoint held `mc.method` in its run config
    (and the module's copy of it) and the map's kind under "method": it loads as the same module."""
    record = train(
        make_config("callbacks=model_checkpoint", "mc.algorithm=batched", "mc.recalibration=scale")
    )
    state = torch.load(record["checkpoint"], map_location="cpu", weights_only=True)
    ours = state["bayesdrive"]
    ours["recalibration"]["method"] = ours["recalibration"].pop("kind")
    for mc in (ours["config"]["mc"], ours["config"]["model"]["mc"]):
        mc["method"] = mc.pop("algorithm")
    old = tmp_path / "old.ckpt"
    torch.save(state, old)

    new, module = load_module(record["checkpoint"]), load_module(old)
    assert checkpoint_config(old)["mc"]["algorithm"] == "batched"
    assert module.mc == new.mc and module.mc.algorithm == "batched"
    assert module.recalibration == new.recalibration and module.recalibration.kind == "scale"
    assert module.run_config == new.run_config
    x = torch.zeros(2, *module.net.input_shape)
    torch.manual_seed(0)
    ref = new.predictor.outputs(x, samples=3)
    torch.manual_seed(0)
    assert torch.equal(module.predictor.outputs(x, samples=3), ref)
