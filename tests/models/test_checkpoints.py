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
