"""Configuration sections as dataclasses: one way to build them from YAML mappings."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, Mapping, Optional, Type, TypeVar

from .errors import InvalidInput

T = TypeVar("T")


def section_from_mapping(cls: Type[T], data: Optional[Mapping[str, Any]], section: str) -> T:
    """Build dataclass ``cls`` from ``data`` (None: defaults).

    An unknown key raises InvalidInput naming ``section.key``; checking the values is
    left to the class.
    """
    if data is not None and not isinstance(data, Mapping):
        raise InvalidInput(f"must be a mapping, got {type(data).__name__}", section)
    data = dict(data or {})
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise InvalidInput(f"unknown key(s) {unknown} (known: {sorted(known)})",
                           f"{section}.{unknown[0]}")
    return cls(**data)


def require_number(value: Any, key: str, positive: bool = False) -> float:
    """Return ``value`` as a finite float >= 0 (> 0 if ``positive``); errors name ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInput(f"must be a number, got {type(value).__name__} {value!r}", key)
    value = float(value)
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise InvalidInput(f"must be {'> 0' if positive else '>= 0'} and finite, got {value}",
                           key)
    return value


def require_positive_ints(cfg: Any, names: Any, section: str) -> None:
    """Raise InvalidInput naming ``section.name`` unless each field is an int >= 1 (no bool)."""
    for name in names:
        value = getattr(cfg, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise InvalidInput(f"must be a positive integer, got {value!r}", f"{section}.{name}")


def read_model_document(directory: str, fmt: str, field: str,
                        name: str = "config.yaml") -> dict:
    """Read a model directory's YAML config; HOIError(MODEL_ERROR) naming ``field``.

    The document must be a mapping whose ``format`` is ``fmt`` (e.g.
    ``hoigpt-tokenizer``): a missing, unreadable or foreign file is an error.
    """
    import os

    import yaml

    from .errors import MODEL_ERROR, HOIError
    path = os.path.join(directory, name)
    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError) as exc:
        raise HOIError(f"cannot read {path}: {exc}", field, MODEL_ERROR) from exc
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise HOIError(f"{path} is not a {fmt} config", field, MODEL_ERROR)
    return doc
