from conceptact.policies.act.configuration_act import ACTConfig
from conceptact.policies.act.modeling_act import ACTPolicy
from conceptact.policies.common.processor import ACTProcessor

__all__ = ["ACTConfig", "ACTPolicy", "ACTProcessor"]
