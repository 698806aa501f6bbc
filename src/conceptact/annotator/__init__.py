"""``conceptact annotate DATASET --web``: annotate episodes in a browser while watching their videos."""

from conceptact.annotator.store import AnnotationStore, ConflictError

__all__ = ["AnnotationStore", "ConflictError"]
