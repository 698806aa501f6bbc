from conceptact.policies.common.processor import ACTProcessor
from conceptact.policies.conceptact_heads.configuration_conceptact_heads import ConceptACTHeadsConfig
from conceptact.policies.conceptact_heads.modeling_conceptact_heads import ConceptACTHeadsPolicy

__all__ = ["ConceptACTHeadsConfig", "ConceptACTHeadsPolicy", "ACTProcessor"]
