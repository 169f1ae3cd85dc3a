"""Configuration sections as dataclasses: one way to build them from YAML mappings."""

from __future__ import annotations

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
    unknown = sorted(set(data) - {f.name for f in fields(cls)})
    if unknown:
        raise InvalidInput(f"unknown key(s) {unknown}", f"{section}.{unknown[0]}")
    return cls(**data)
