from conceptact.policies.lav_act.configuration_lav_act import LAVACTConfig
from conceptact.policies.lav_act.modeling_lav_act import LAVACTPolicy

__all__ = ["LAVACTConfig", "LAVACTPolicy"]
