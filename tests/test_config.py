import pytest
from omegaconf import OmegaConf

from bayesdrive.config import ConfigError, validate


@pytest.mark.parametrize("kind", ["element", "spatial", "gaussian", "gaussian_spatial", "none"])
def test_every_dropout_option_composes_with_the_paper_keep_probabilities(make_config, kind: str) -> None:
    cfg = make_config(f"dropout={kind}", tiny=False)
    validate(cfg)
    assert cfg.model.net.dropout_kind == kind
    assert (cfg.model.net.keep_prob_conv, cfg.model.net.keep_prob_fc) == (0.9, 0.5)


def test_paper_experiment(make_config) -> None:
    cfg = make_config("experiment=paper", tiny=False)
    assert cfg.dropout.kind == "spatial" and cfg.mc.samples == 50
    assert cfg.model.optimizer._target_ == "torch.optim.SGD"


def test_range_errors_name_the_key(make_config) -> None:
    cfg = make_config()
    cfg.dropout.keep_prob.fc = 1.2
    with pytest.raises(ConfigError, match=r"dropout.keep_prob.fc must be in \(0, 1\], got 1.2"):
        validate(cfg)


def test_unknown_keys_are_rejected_by_the_schema(make_config) -> None:
    cfg = make_config()
    with pytest.raises(Exception, match="sample"):
        OmegaConf.update(cfg, "mc.sample", 3, merge=True)
