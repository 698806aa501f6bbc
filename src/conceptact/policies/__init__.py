"""ACT-family policies. Each method folder holds configuration, modeling and processor (STYLE §1)."""

from conceptact.policies.factory import (
    CONCEPT_METHODS,
    POLICIES,
    count_parameters,
    load_policy,
    make_config,
    make_policy,
    parameter_table,
)

__all__ = [
    "CONCEPT_METHODS",
    "POLICIES",
    "count_parameters",
    "load_policy",
    "make_config",
    "make_policy",
    "parameter_table",
]
