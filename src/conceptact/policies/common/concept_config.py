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
            raise ValueError(
                f"{owner}.concept_schema: expected {{class: [values]}} or a ConceptSchema, got {value!r}"
            ) from err
    if len(schema) == 0:
        raise ValueError(
            f"{owner}.concept_schema: a concept policy needs at least one concept class "
            "(from the dataset's meta/concepts.json or the task)"
        )
    return schema


class ConceptConfigMixin:
    """What every concept-policy config shares: schema coercion, the common checks, the schema's JSON form.

    Put it before ``ACTConfig`` in the bases; it adds no dataclass fields of its own.
    """

    def _validate_concepts(self) -> None:
        owner = type(self).__name__
        self.concept_schema = coerce_schema(self.concept_schema, owner)
        if not 0.0 <= self.label_smoothing < 1.0:
            raise ValueError(f"{owner}.label_smoothing={self.label_smoothing}: expected 0 ≤ ε < 1")
        if self.concept_weight < 0:
            raise ValueError(f"{owner}.concept_weight={self.concept_weight}: must be ≥ 0")

    @property
    def schema(self) -> ConceptSchema:
        return self.concept_schema

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out["concept_schema"] = self.concept_schema.to_list()
        return out
