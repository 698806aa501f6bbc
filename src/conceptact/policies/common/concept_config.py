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
        if (self.concept_weight_start is None) != (self.concept_weight_ramp is None):
            raise ValueError(
                f"{owner}: concept_weight_start={self.concept_weight_start!r} and concept_weight_ramp="
                f"{self.concept_weight_ramp!r} go together (a λ schedule needs both; neither: λ constant)"
            )
        if self.concept_weight_ramp is not None:
            ramp = tuple(int(s) for s in self.concept_weight_ramp)
            if len(ramp) != 2 or not 0 <= ramp[0] <= ramp[1] or self.concept_weight_start < 0:
                raise ValueError(
                    f"{owner}.concept_weight_ramp={self.concept_weight_ramp!r}: expected (first, last) training "
                    f"steps with 0 ≤ first ≤ last, and concept_weight_start ≥ 0"
                )
            self.concept_weight_ramp = ramp

    def concept_weight_at(self, step: int | None) -> float:
        """λ at training step ``step``: ``concept_weight_start`` until the ramp's first step, ``concept_weight``
        from its last, linear between; ``concept_weight`` without a schedule or without a step (outside training).
        """
        if self.concept_weight_ramp is None or step is None:
            return float(self.concept_weight)
        first, last = self.concept_weight_ramp
        if step <= first:
            return float(self.concept_weight_start)
        if step >= last:
            return float(self.concept_weight)
        t = (step - first) / (last - first)
        return float(self.concept_weight_start + t * (self.concept_weight - self.concept_weight_start))

    @property
    def schema(self) -> ConceptSchema:
        return self.concept_schema

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out["concept_schema"] = self.concept_schema.to_list()
        return out
