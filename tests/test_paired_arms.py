"""The two arms of one seed are a block: spatial and element dropout with the same seed start from the
same weights and see the same frames in the same order with the same augmentation draws."""

from __future__ import annotations

import json

import pytest

from bayesdrive.apps.train import train
from conftest import compose_config

AUGMENTED = (
    "debug=tiny",
    "mc.precision=fp32",
    "trainer.max_epochs=2",
    "data.batch_size=16",
    "data.source.train_drives=1",
    "data.source.frames_per_drive=48",  # drives long enough for several curvatures
    "dropout.warmup_steps=0",  # the curriculum's noise-free steps would make the arms train alike
    "+data.augment._target_=bayesdrive.data.augment.Augment",
)


@pytest.fixture(scope="module")
def arms(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int], tuple[dict, dict]]:
    """(dropout, seed) -> (what the probe saw, the job's record)."""
    out = {}
    for kind, seed in (("spatial", 3), ("element", 3), ("spatial", 4)):
        folder = tmp_path_factory.mktemp(f"{kind}-{seed}")
        probe = (
            "+callbacks.probe._target_=pairing_probe.PairingProbe",
            f"+callbacks.probe.out={folder / 'probe.json'}",
        )
        record = train(compose_config([*AUGMENTED, f"dropout={kind}", f"seed={seed}", *probe], folder))
        out[(kind, seed)] = json.loads((folder / "probe.json").read_text()), record
    return out


def test_both_arms_of_a_seed_share_init_order_and_augmentation(arms: dict) -> None:
    (spatial, spatial_record), (element, element_record) = arms[("spatial", 3)], arms[("element", 3)]
    assert spatial["init"] == element["init"] and len(spatial["init"]) == 20  # 10 layers: weight and bias
    assert len(spatial["batches"]) == 6  # 2 epochs of 48 frames in batches of 16
    assert spatial["batches"] == element["batches"]  # frame order, pixels after augmentation, labels
    epochs = [[i for e, idx, _, _ in spatial["batches"] if e == epoch for i in idx] for epoch in (0, 1)]
    assert sorted(epochs[0]) == sorted(epochs[1]) and epochs[0] != epochs[1]  # reshuffled per epoch
    # The arms differ where they should: the dropout masks, hence the training losses.
    assert spatial_record["convergence"]["train_loss"] != element_record["convergence"]["train_loss"]


def test_another_seed_is_another_block(arms: dict) -> None:
    three, four = arms[("spatial", 3)][0], arms[("spatial", 4)][0]
    assert all(three["init"][k] != four["init"][k] for k in three["init"] if k.endswith("weight"))
    assert [b[1] for b in three["batches"]] != [b[1] for b in four["batches"]]
    assert [b[2] for b in three["batches"]] != [b[2] for b in four["batches"]]


def test_the_record_has_the_variance_against_training_label_density(arms: dict) -> None:
    record = arms[("spatial", 3)][1]
    for split in ("val", "test"):
        scarcity = record["scarcity"][split]
        assert -1.0 <= scarcity["density_spearman"] <= 1.0 and scarcity["var_ratio"] > 0
        assert scarcity["n"] == record[split]["n"] == 48  # one drive of 48 frames
