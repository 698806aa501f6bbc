"""ConceptACT, ConceptACT-Heads and LAV-ACT as LeRobot policy types (``--policy.type=conceptact``,
``conceptact_heads``, ``lav_act``), and the simulated benchmark as a LeRobot env (``--env.type=conceptact``).
LeRobot imports this package at start-up because its installed name starts with ``lerobot_policy_``;
importing it registers the three policy config classes and the env config.
"""

from lerobot_policy_conceptact.configuration_conceptact import ConceptACTConfig, ConceptACTHeadsConfig, LAVACTConfig
from lerobot_policy_conceptact.env import ConceptActEnvConfig, LeRobotTaskEnv
from lerobot_policy_conceptact.modeling_conceptact import ConceptACTHeadsPolicy, ConceptACTPolicy, LAVACTPolicy
from lerobot_policy_conceptact.processor_conceptact import make_pre_post_processors

__all__ = [
    "ConceptACTConfig",
    "ConceptACTHeadsConfig",
    "LAVACTConfig",
    "ConceptACTPolicy",
    "ConceptACTHeadsPolicy",
    "LAVACTPolicy",
    "make_pre_post_processors",
    "ConceptActEnvConfig",
    "LeRobotTaskEnv",
]
