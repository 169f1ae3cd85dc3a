"""The duration a prompt states ("for 10 seconds", "a 6-second lift", "over half a minute").

The language model reads durations from its training phrases, but not reliably from
wording it never saw (a "for 10 seconds" prompt has come out 0.8 s long), so a duration
written in the prompt is read here and given to the grammar, which then makes the
sequence exactly that long. Only a single stated duration is read: a prompt that names
two ("hold it for 2 seconds, then put it down over 5 seconds") times its parts, not the
whole, and is left to the model. An explicit duration (the request's ``duration``)
always wins over the text.
"""

from __future__ import annotations

import re
from typing import Optional

_WORDS = {
    "a": 1, "an": 1, "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6,
    "seven": 7, "eight": 8, "nine": 9, "ten": 10, "eleven": 11, "twelve": 12,
    "thirteen": 13, "fourteen": 14, "fifteen": 15, "sixteen": 16, "seventeen": 17,
    "eighteen": 18, "nineteen": 19, "twenty": 20, "thirty": 30, "forty": 40, "fifty": 50,
    "sixty": 60}

_NUMBER = r"(?P<num>\d+(?:\.\d+)?|half an?|" + "|".join(sorted(_WORDS, key=len, reverse=True)) \
    + r")(?P<half> and a half)?"
_UNIT = (r"(?P<unit>seconds?|secs?\b|s\b|minutes?|mins?\b)")
_PHRASE = re.compile(r"(?<![\w.])" + _NUMBER + r"[\s-]*" + _UNIT, re.IGNORECASE)


def _value(number: str, half: bool) -> float:
    word = number.lower()
    if word.startswith("half"):
        value = 0.5
    elif word in _WORDS:
        value = float(_WORDS[word])
    else:
        value = float(word)
    return value + (0.5 if half else 0.0)


def duration_in_text(text: str) -> Optional[float]:
    """Seconds of the one duration ``text`` states, else None (none, or several)."""
    found = []
    for match in _PHRASE.finditer(text or ""):
        number, unit = match.group("num"), match.group("unit")
        if not number[0].isdigit() and unit.lower() == "s":
            continue  # "one s...": only a figure takes the bare "s"
        if number.lower() in ("a", "an") and unit.lower().startswith("s"):
            continue  # "a second mug" is an ordinal more often than a duration
        seconds = _value(number, bool(match.group("half")))
        if unit.lower().startswith("m"):
            seconds *= 60.0
        found.append(seconds)
    if len(found) != 1 or not found[0] > 0:
        return None
    return found[0]


__all__ = ["duration_in_text"]
