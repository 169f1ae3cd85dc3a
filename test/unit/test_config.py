"""Unit tests of hoigpt_ros.core.config."""

from dataclasses import dataclass

import pytest

from hoigpt_ros.core.config import section_from_mapping
from hoigpt_ros.core.errors import InvalidInput

pytestmark = pytest.mark.unit


@dataclass
class Section:
    size: int = 3
    name: str = "x"


def test_section_from_mapping_builds_defaults_and_overrides():
    assert section_from_mapping(Section, None, "s") == Section()
    assert section_from_mapping(Section, {"size": 5}, "s") == Section(size=5)


def test_section_from_mapping_names_an_unknown_key_and_a_non_mapping():
    with pytest.raises(InvalidInput, match="s.colour") as err:
        section_from_mapping(Section, {"colour": 1, "size": 2}, "s")
    assert err.value.field == "s.colour"
    with pytest.raises(InvalidInput, match="mapping") as err:
        section_from_mapping(Section, [1, 2], "s")
    assert err.value.field == "s"
