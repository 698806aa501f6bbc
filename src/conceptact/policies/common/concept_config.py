"""The concept schema as a config field: stored as JSON-friendly lists, exposed as a ``ConceptSchema``."""

from __future__ import annotations

from typing import Any

from conceptact.concepts import ConceptSchema


def coerce_schema(value: Any, owner: str) -> ConceptSchema:
    """Accept a ConceptSchema, ``{class: values}`` or ``[{"name", "values"}]``; the schema must be non-empty."""
    if isinstance(value, ConceptSchema):
        schema = value
    elif value is None:
        schema = ConceptSchema()
    else:
        try:
            schema = ConceptSchema.from_dict(value)
        except (TypeError, AttributeError) as err:
            raise ValueError(f"{owner}.concept_schema: expected {{class: [values]}} or a ConceptSchema, "
                             f"got {value!r}") from err
    if len(schema) == 0:
        raise ValueError(f"{owner}.concept_schema: a concept policy needs at least one concept class "
                         "(from the dataset's meta/concepts.json or the task)")
    return schema
