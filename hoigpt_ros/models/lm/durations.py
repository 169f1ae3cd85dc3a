"""The duration a prompt states ("for 10 seconds", "a 6-second lift", "over half a minute").

The language model reads durations from its training phrases, but not reliably from
wording it never saw (a "for 10 seconds" prompt has come out 0.8 s long), so a duration
written in the prompt is read here and given to the grammar, which then makes the
sequence exactly that long. Only a single stated duration is read: a prompt that names
two ("hold it for 2 seconds, then put it down over 5 seconds") times its parts, not the
whole, and is left to the model, as is a range ("2-3 seconds"), a delay ("after 3
seconds"), a period ("every 2 seconds", "2 seconds each") or a unit not read (hours,
milliseconds). An explicit duration (the request's ``duration``) always wins over the
text.
"""

from __future__ import annotations

import re
from typing import Optional

_WORDS = {
    "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7,
    "eight": 8, "nine": 9, "ten": 10, "eleven": 11, "twelve": 12, "thirteen": 13,
    "fourteen": 14, "fifteen": 15, "sixteen": 16, "seventeen": 17, "eighteen": 18,
    "nineteen": 19, "twenty": 20, "thirty": 30, "forty": 40, "fifty": 50, "sixty": 60}
_WORD_ALT = "|".join(sorted(_WORDS, key=len, reverse=True))

# the number: a figure, a number word or "half a"; "and a half" after it or the unit
_PHRASE = re.compile(
    r"(?<![\w.,/\-–])(?P<num>\d+(?:\.\d+)?|(?:half an?|" + _WORD_ALT + r")\b)"
    r"(?P<half> and a half)?[\s-]*"
    r"(?P<unit>seconds?|secs?|minutes?|mins?|s(?=$|[.,;:!?)\]]))\b"
    r"(?P<half_after> and a half\b)?", re.IGNORECASE)
# a number run into another one before it: "twenty-five", "2-3", "3 1/2", "2 to 3"
_JOINED = re.compile(r"(?:\d|\b(?:" + _WORD_ALT + r"))\s*(?:[,/\-–]|\s|\bto\b|\bor\b)\s*$",
                     re.IGNORECASE)
# a duration that is not the motion's length: a delay, a period, a share or a comparison
_NOT_LENGTH_BEFORE = re.compile(r"\b(?:after|wait(?:ing)?|pause|every|each|per)\s+$",
                                re.IGNORECASE)
_NOT_LENGTH_AFTER = re.compile(r"^\s*(?:later|ago|after|before|earlier|each|apiece|per|"
                               r"apart|slower|faster|longer|shorter|more|less|of|into)\b",
                               re.IGNORECASE)
# "a minute" is a length only after these ("in a minute" means soon)
_A_MINUTE = re.compile(r"\b(?:for|over|lasting|takes?|taking)\s+an?\s+minute\b"
                       r"(?P<half> and a half\b)?", re.IGNORECASE)
_OTHER_UNITS = re.compile(r"\b(?:hours?|hrs?|milliseconds?|ms)\b", re.IGNORECASE)


def _value(number: str, halves: int) -> float:
    word = number.lower()
    value = 0.5 if word.startswith("half") else float(_WORDS.get(word, 0) or word)
    return value + 0.5 * halves


def duration_in_text(text: str) -> Optional[float]:
    """Seconds of the one duration ``text`` states, else None.

    None when the text states none, several, a range ("2-3 seconds"), a delay or a
    period ("after 3 seconds", "every 2 seconds", "2 seconds each"), or a unit it does
    not read (hours, milliseconds): a wrong length is worse than the model's own.
    """
    text = text or ""
    if _OTHER_UNITS.search(text):
        return None
    found = []
    for match in _PHRASE.finditer(text):
        number, unit = match.group("num"), match.group("unit").lower()
        before, after = text[:match.start()], text[match.end():]
        if (_JOINED.search(before) or _NOT_LENGTH_BEFORE.search(before)
                or _NOT_LENGTH_AFTER.search(after)):
            return None
        if unit == "s" and not number[0].isdigit():
            continue  # "one s...": only a figure takes the bare "s"
        halves = bool(match.group("half")) + bool(match.group("half_after"))
        seconds = _value(number, halves) * (60.0 if unit.startswith("m") else 1.0)
        found.append(seconds)
    found += [60.0 + 30.0 * bool(m.group("half")) for m in _A_MINUTE.finditer(text)]
    if len(found) != 1 or not found[0] > 0:
        return None
    return found[0]


_LEAD = re.compile(r"(?:,\s*)?\b(?:for|over|in|within|lasting|taking|during)\s+"
                   r"(?:about\s+|around\s+|roughly\s+|some\s+)?$", re.IGNORECASE)


def without_durations(text: str) -> str:
    """``text`` without its duration phrases ("for 10 seconds", "over a minute" …).

    Every phrase :func:`duration_in_text` would look at goes, with the "for" / "over" /
    "in" before it: what is left says what to do, not for how long.
    """
    text = _A_MINUTE.sub(" ", text or "")
    out, last = [], 0
    for m in _PHRASE.finditer(text):
        lead = _LEAD.search(text, last, m.start())
        out.append(text[last:lead.start() if lead else m.start()])
        last = m.end()
    out.append(text[last:])
    return re.sub(r"\s+", " ", " ".join(out)).strip()


__all__ = ["duration_in_text", "without_durations"]
