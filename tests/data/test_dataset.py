"""The torch training Dataset: sample contents, action chunks, concepts, caching, several datasets."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from conceptact.concepts import ConceptSchema
from conceptact.data import EpisodeFrameDataset, LeRobotDataset, combined_stats

from .conftest import CAMERAS, episode_arrays, image, make_dataset


def test_sample_contents_and_action_chunk(dataset_root):
    fd = EpisodeFrameDataset(LeRobotDataset(dataset_root), chunk_size=4)
    assert len(fd) == 19 and fd.state_dim == 6 and fd.action_dim == 6
    s = fd[6 + 5]  # episode 1 (8 frames), frame 5
    states, actions = episode_arrays(1, 8)
    torch.testing.assert_close(s["observation.state"], torch.from_numpy(states[5]))
    torch.testing.assert_close(s["action"][:3], torch.from_numpy(actions[5:8]))
    torch.testing.assert_close(s["action"][3], torch.from_numpy(actions[7]))  # padded with the last action
    assert s["action_is_pad"].tolist() == [False, False, False, True]
    assert s["episode_index"].item() == 1 and s["task"] == "Pick up the green cylinder"
    img = s[CAMERAS[1]]
    assert img.shape == (3, 24, 32) and img.dtype == torch.float32 and 0 <= img.min() and img.max() <= 1
    want = torch.from_numpy(image(1, 5, 1)).permute(2, 0, 1).float() / 255
    assert (img - want).abs().mean() < 0.03


def test_concepts_per_frame_follow_the_episode(dataset_root):
    fd = EpisodeFrameDataset(LeRobotDataset(dataset_root), chunk_size=2)
    assert fd.concept_schema.names == ["shape", "color"]
    assert fd[0]["concepts"].tolist() == [0, 0] and fd[5]["concepts"].tolist() == [0, 0]
    assert fd[6]["concepts"].tolist() == [1, 1]
    assert fd[18]["concepts"].tolist() == [-1, -1] and fd[18]["concepts"].dtype == torch.int64


def test_explicit_schema_maps_by_name(dataset_root):
    schema = ConceptSchema.from_dict(
        {"color": ["blue", "green", "red"], "zone": ["A", "B"], "shape": ["cube", "cylinder", "rectangle"]}
    )
    fd = EpisodeFrameDataset(LeRobotDataset(dataset_root), chunk_size=2, concept_schema=schema)
    assert fd[6]["concepts"].tolist() == [1, -1, 1]  # green, unknown zone, cylinder


def test_episode_selection_and_resize(dataset_root):
    ds = LeRobotDataset(dataset_root)
    fd = EpisodeFrameDataset(ds, chunk_size=3, episodes=[2, 0], image_size=(12, 16))
    assert len(fd) == 5 + 6
    s = fd[0]
    assert s["episode_index"].item() == 2 and s[CAMERAS[0]].shape == (3, 12, 16)


def test_random_access_decodes_each_episode_once(dataset_root):
    ds = LeRobotDataset(dataset_root)
    fd = EpisodeFrameDataset(ds, chunk_size=2)
    for i in np.random.default_rng(0).integers(0, len(fd), 60):
        fd[int(i)]
    assert ds.cache.decodes == ds.num_episodes * len(CAMERAS)


def test_disk_cache_is_reused(dataset_root, tmp_path):
    first = LeRobotDataset(dataset_root, cache_dir=tmp_path)
    frames = first.frames(1, CAMERAS[0]).copy()
    second = LeRobotDataset(dataset_root, cache_dir=tmp_path)
    np.testing.assert_array_equal(second.frames(1, CAMERAS[0]), frames)
    assert first.cache.decodes == 1 and second.cache.decodes == 0


def test_several_datasets_and_combined_stats(dataset_root, tmp_path):
    other = LeRobotDataset(make_dataset(tmp_path / "other", lengths=(4,), concepts=False))
    main = LeRobotDataset(dataset_root)
    fd = EpisodeFrameDataset([main, other], chunk_size=2, episodes=[[0], None])
    assert len(fd) == 6 + 4
    assert fd[7]["concepts"].tolist() == [-1, -1]  # the other dataset has no annotations
    stats = combined_stats([main, other])
    actions = np.concatenate([main.data["action"], other.data["action"]])
    np.testing.assert_allclose(stats["action"]["mean"], actions.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats["action"]["std"], actions.std(0), rtol=1e-5, atol=1e-6)
    assert set(fd.stats()) == {"observation.state", "action", *CAMERAS}


def test_rejects_mismatched_layouts(dataset_root, tmp_path):
    one_cam = LeRobotDataset(make_dataset(tmp_path / "one", lengths=(2,), cameras=CAMERAS[:1]))
    with pytest.raises(ValueError, match="cameras .* differ"):
        EpisodeFrameDataset([LeRobotDataset(dataset_root), one_cam], chunk_size=2)


def test_works_with_a_dataloader(dataset_root):
    fd = EpisodeFrameDataset(LeRobotDataset(dataset_root), chunk_size=3)
    batch = next(iter(torch.utils.data.DataLoader(fd, batch_size=4, shuffle=True)))
    assert batch["action"].shape == (4, 3, 6) and batch["concepts"].shape == (4, 2)
    assert batch[CAMERAS[0]].shape == (4, 3, 24, 32) and len(batch["task"]) == 4
