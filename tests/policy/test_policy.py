"""Behaviour cloning on tiny data sets: the data set layout, training, checkpoints, and the
policy executor on the real MuJoCo scene."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from stepstl.errors import OutputExistsError
from stepstl.policy.dataset import (
    DatasetError,
    Episode,
    episodes,
    image_key,
    read_info,
    write_dataset,
)
from stepstl.policy.model import ModelConfig
from stepstl.policy.train import (
    TrainConfig,
    load_policy,
    save_checkpoint,
    train,
)

SIZE = 32  # the smallest images the default model takes (16 px after its 2x pooling)


def synthetic_episode(seed: int, frames: int = 12) -> Episode:
    """A bright square moves across the front image; the action points at it, so the policy
    has to read the image (the state alone does not tell)."""
    rng = np.random.default_rng(seed)
    front = np.full((frames, SIZE, SIZE, 3), 40, np.uint8)
    wrist = np.full((frames, SIZE, SIZE, 3), 90, np.uint8)
    action = np.zeros((frames, 5), np.float32)
    state = rng.normal(0, 0.01, (frames, 5)).astype(np.float32)
    for t in range(frames):
        x, y = rng.integers(2, SIZE - 8, 2)
        front[t, y:y + 6, x:x + 6] = 250
        action[t, :2] = [(x - SIZE / 2) / SIZE, (y - SIZE / 2) / SIZE]
        action[t, 4] = 0.08 if t < frames // 2 else 0.0
    return Episode({"front": front, "wrist": wrist}, state, action, layout_seed=seed)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("demos")
    info = write_dataset(root, [synthetic_episode(0), synthetic_episode(1), synthetic_episode(2)],
                         fps=50.0, task="point at the square", recording={"scenario": "synthetic"})
    return root, info


@pytest.fixture(scope="module")
def trained(data):
    root, _ = data
    cfg = TrainConfig(epochs=150, batch_size=32, lr=3e-3, val_fraction=0.34, shift=0, threads=1,
                      frame_stride=1)
    return train(root, cfg, ModelConfig(cameras=("front", "wrist"), image_size=(SIZE, SIZE),
                                        channels=(8, 8, 16), hidden=64))


def test_dataset_follows_the_lerobot_layout(data):
    root, info = data
    meta = json.loads((root / "meta" / "info.json").read_text())
    assert meta["fps"] == 50.0 and meta["total_episodes"] == 3 and meta["total_frames"] == 36
    for key in ("observation.images.front", "observation.images.wrist", "observation.state",
                "action", "episode_index", "frame_index", "timestamp", "index", "task_index"):
        assert key in meta["features"]
    assert meta["features"]["action"]["names"][-1] == "gripper_width"
    lines = (root / "meta" / "episodes.jsonl").read_text().splitlines()
    assert [json.loads(x)["length"] for x in lines] == [12, 12, 12]
    stats = json.loads((root / "meta" / "stats.json").read_text())
    assert len(stats["action"]["mean"]) == 5 and len(stats[image_key("front")]["std"]) == 3
    eps = list(episodes(root))
    assert eps[1]["index"][0] == 12 and list(eps[2]["episode_index"]) == [2] * 12
    assert eps[0]["timestamp"][1] == pytest.approx(0.02)
    np.testing.assert_array_equal(eps[0][image_key("front")], synthetic_episode(0).images["front"])
    assert info.cameras == ("front", "wrist") and info.image_size == (SIZE, SIZE)


def test_dataset_digest_changes_with_the_data_and_writing_refuses_to_overwrite(data, tmp_path):
    root, info = data
    assert read_info(root).digest == info.digest
    copy = tmp_path / "copy"
    write_dataset(copy, [synthetic_episode(0), synthetic_episode(1), synthetic_episode(5)],
                  fps=50.0, task="point at the square", recording={"scenario": "synthetic"})
    assert read_info(copy).digest != info.digest
    with pytest.raises(OutputExistsError, match="not empty"):
        write_dataset(copy, [synthetic_episode(0)], fps=50.0, task="x", recording={})
    with pytest.raises(DatasetError, match="no meta/info.json"):
        read_info(tmp_path / "nothing")


def test_training_loss_falls_and_validation_is_held_out(trained):
    log = trained.log
    assert log[-1].train_loss < 0.2 * log[0].train_loss
    assert trained.val_episodes == (2,) and trained.train_episodes == (0, 1)
    assert np.isfinite(log[-1].val_loss)


def test_trained_policy_reproduces_its_training_actions(trained):
    policy = trained.policy
    errs, grips = [], []
    for seed in (0, 1):
        ep = synthetic_episode(seed)
        for t in range(len(ep)):
            a = policy.act({c: ep.images[c][t] for c in ep.images}, ep.state[t])
            errs.append(np.abs(a[:2] - ep.action[t, :2]))
            grips.append(a[4] == pytest.approx(float(ep.action[t, 4])))
    # actions span about +-0.4: a tenth of that on average, and every gripper command right
    assert float(np.mean(errs)) < 0.04
    assert all(grips)


def test_checkpoint_round_trip_and_refusal_to_overwrite(trained, data, tmp_path):
    path = save_checkpoint(trained.policy, tmp_path / "p.pt")
    back = load_policy(path)
    ep = synthetic_episode(2)
    for t in (0, 7):
        obs = {c: ep.images[c][t] for c in ep.images}
        np.testing.assert_allclose(back.act(obs, ep.state[t]), trained.policy.act(obs, ep.state[t]))
    assert back.meta["dataset"]["digest"] == data[1].digest
    assert back.meta["train"]["epochs"] == 150 and len(back.meta["log"]) == 150
    with pytest.raises(OutputExistsError, match="already exists"):
        save_checkpoint(trained.policy, path)
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(DatasetError, match="not a readable policy checkpoint"):
        load_policy(tmp_path / "junk.pt")
    with pytest.raises(DatasetError, match="does not exist"):
        load_policy(tmp_path / "missing.pt")


def test_training_is_deterministic_for_a_seed(data):
    root, _ = data
    cfg = TrainConfig(epochs=2, batch_size=16, threads=1, shift=2, frame_stride=1)
    model = ModelConfig(image_size=(SIZE, SIZE), channels=(8, 8, 8), hidden=16)
    a, b = train(root, cfg, model), train(root, cfg, model)
    assert [e.train_loss for e in a.log] == [e.train_loss for e in b.log]


def test_policy_rejects_images_of_the_wrong_size(trained):
    with pytest.raises(DatasetError, match="camera 'front' at 32x32"):
        trained.policy.act({"front": np.zeros((8, 8, 3), np.uint8),
                            "wrist": np.zeros((32, 32, 3), np.uint8)}, np.zeros(5))
