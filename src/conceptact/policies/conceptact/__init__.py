from conceptact.policies.common.processor import ACTProcessor
from conceptact.policies.conceptact.configuration_conceptact import ConceptACTConfig
from conceptact.policies.conceptact.modeling_conceptact import ConceptACTPolicy

__all__ = ["ConceptACTConfig", "ConceptACTPolicy", "ACTProcessor"]
