"""``gym_conceptact``: the module LeRobot imports for ``--env.type=conceptact`` when the gym ids are missing
(it tries ``gym_<type>``); importing it registers them (``lerobot_policy_conceptact.env``).
"""

import lerobot_policy_conceptact.env  # noqa: F401
