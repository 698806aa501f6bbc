"""Batch and feature keys shared by data, policies, simulation and training.

LeRobot treats every key starting with ``observation.`` as a policy input and ``action`` as the output, so
concept targets deliberately live under a different prefix (SPEC §4).
"""

OBS_STATE = "observation.state"
OBS_IMAGES = "observation.images"  # camera keys are f"{OBS_IMAGES}.{camera}"
ACTION = "action"
ACTION_IS_PAD = "action_is_pad"
CONCEPTS = "concepts"  # (B, K) int64 per-class value index, -1 when unknown
TASK = "task"  # the episode's task string (LAV-ACT's description)
EPISODE_INDEX = "episode_index"
FRAME_INDEX = "frame_index"
INDEX = "index"
TIMESTAMP = "timestamp"
TASK_INDEX = "task_index"

UNKNOWN_CONCEPT = -1


def image_key(camera: str) -> str:
    return f"{OBS_IMAGES}.{camera}"


def camera_name(key: str) -> str:
    prefix = OBS_IMAGES + "."
    if not key.startswith(prefix):
        raise ValueError(f"{key!r} is not an image key (expected {prefix}<camera>)")
    return key[len(prefix) :]
