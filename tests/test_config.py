import pytest
from omegaconf import OmegaConf

from bayesdrive.config import validate
from bayesdrive.errors import ConfigError


@pytest.mark.parametrize("kind", ["element", "spatial", "gaussian", "gaussian_spatial", "none"])
def test_every_dropout_option_composes_with_the_paper_keep_probabilities(make_config, kind: str) -> None:
    cfg = make_config(f"dropout={kind}", tiny=False)
    validate(cfg)
    assert cfg.model.net.dropout_kind == kind
    assert (cfg.model.net.keep_prob_conv, cfg.model.net.keep_prob_fc) == (0.9, 0.5)


def test_paper_experiment_keeps_the_papers_settings_and_the_recipe(make_config) -> None:
    cfg = make_config("experiment=paper", tiny=False)
    default = make_config(tiny=False)
    assert cfg.dropout.kind == "spatial" and cfg.mc.samples == 50
    assert (cfg.dropout.keep_prob.conv, cfg.dropout.keep_prob.fc) == (0.9, 0.5)
    assert cfg.model.optimizer == default.model.optimizer and cfg.dropout.warmup_steps > 0
    assert cfg.trainer.max_epochs == default.trainer.max_epochs  # the data source's recipe
    literal = make_config("experiment=paper_literal", tiny=False)
    assert literal.model.optimizer._target_ == "torch.optim.SGD" and literal.dropout.warmup_steps == 0
    assert literal.trainer.max_epochs == 20 and literal.mc.samples == 50


def test_range_errors_name_the_key(make_config) -> None:
    cfg = make_config()
    cfg.dropout.keep_prob.fc = 1.2
    with pytest.raises(ConfigError, match=r"dropout.keep_prob.fc must be in \(0, 1\], got 1.2"):
        validate(cfg)


def test_unknown_keys_are_rejected_by_the_schema(make_config) -> None:
    cfg = make_config()
    with pytest.raises(Exception, match="sample"):
        OmegaConf.update(cfg, "mc.sample", 3, merge=True)
