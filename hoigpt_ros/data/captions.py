"""Caption wording shared by the ARCTIC/GRAB loaders and the procedural corpus.

The canonical form follows Text2HOI: ``"<Action> <object> with left hand."`` (or
``right hand`` / ``both hands``). Multi-action sequences chain clauses with
``then``. Paraphrases come from two disjoint template sets: :data:`TRAIN_TEMPLATES`
(used for training captions) and :data:`HELDOUT_TEMPLATES` (kept out of training, for
evaluating generalisation to unseen phrasings).
"""

from __future__ import annotations

from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import InvalidInput

HANDS = ("left", "right", "both")
_HAND_PHRASE = {"left": "left hand", "right": "right hand", "both": "both hands"}

# (third person, present participle, past participle) for verbs the rules miss.
_IRREGULAR: Dict[str, Tuple[str, str, str]] = {
    "hand over": ("hands over", "handing over", "handed over"),
    "pick up": ("picks up", "picking up", "picked up"),
    "put down": ("puts down", "putting down", "put down"),
    "shake": ("shakes", "shaking", "shaken"),
    "pour": ("pours", "pouring", "poured"),
    "pass": ("passes", "passing", "passed"),
    "open": ("opens", "opening", "opened"),
    "drink": ("drinks from", "drinking from", "drunk from"),
    "see": ("looks through", "looking through", "looked through"),
    "eat": ("eats", "eating", "eaten"),
    "squeeze": ("squeezes", "squeezing", "squeezed"),
    "use": ("uses", "using", "used"),
    "play": ("plays", "playing", "played"),
    "offhand": ("hands off", "handing off", "handed off"),
    "stamp": ("stamps with", "stamping with", "stamped with"),
    "brush": ("brushes with", "brushing with", "brushed with"),
    "toast": ("toasts with", "toasting with", "toasted with"),
    "fly": ("flies", "flying", "flown"),
    "call": ("calls with", "calling with", "called with"),
}
# Base forms that need a preposition in front of the object.
_BASE_WITH_OBJECT = {"drink": "drink from", "see": "look through", "offhand": "hand off",
                     "stamp": "stamp with", "brush": "brush with", "toast": "toast with",
                     "call": "call with"}


def verb_forms(verb: str) -> Tuple[str, str, str, str]:
    """Return (base, third person, present participle, past participle) of a verb."""
    verb = verb.strip().lower()
    if not verb:
        raise InvalidInput("empty verb", "verb")
    base = _BASE_WITH_OBJECT.get(verb, verb)
    if verb in _IRREGULAR:
        return (base,) + _IRREGULAR[verb]
    head, _, rest = verb.partition(" ")
    tail = f" {rest}" if rest else ""
    if head.endswith(("s", "sh", "ch", "x", "z")):
        third = head + "es"
    elif head.endswith("y") and head[-2:-1] not in "aeiou":
        third = head[:-1] + "ies"
    else:
        third = head + "s"
    if head.endswith("e") and not head.endswith("ee"):
        ing, past = head[:-1] + "ing", head + "d"
    elif head.endswith("y") and head[-2:-1] not in "aeiou":
        ing, past = head + "ing", head[:-1] + "ied"
    else:
        ing, past = head + "ing", head + "ed"
    return base, third + tail, ing + tail, past + tail


def hand_phrase(hands: str) -> str:
    """'left hand' / 'right hand' / 'both hands'."""
    if hands not in _HAND_PHRASE:
        raise InvalidInput(f"must be one of {HANDS}, got {hands!r}", "hands")
    return _HAND_PHRASE[hands]


def hands_from_contact(contact: np.ndarray, min_frames: int = 1) -> Optional[str]:
    """Hand wording from (T, 2) [left, right] contact labels; ``None`` if neither touches.

    A hand counts when it is in contact on at least ``min_frames`` frames.
    """
    c = np.asarray(contact, dtype=bool)
    if c.ndim != 2 or c.shape[1] != 2:
        raise InvalidInput(f"must have shape (T, 2), got {c.shape}", "contact")
    left, right = (c.sum(axis=0) >= max(1, int(min_frames))).tolist()
    if left and right:
        return "both"
    if left:
        return "left"
    if right:
        return "right"
    return None


def _the_hand(hands: str) -> str:
    """Return 'the left hand' / 'the right hand' / 'both hands'."""
    return hand_phrase(hands) if hands == "both" else f"the {hand_phrase(hands)}"


def _their_hand(hands: str) -> str:
    """'their left hand' / 'their right hand' / 'both hands'."""
    return hand_phrase(hands) if hands == "both" else f"their {hand_phrase(hands)}"


def object_display_name(object_id: str) -> str:
    """Return a readable noun for an object id ('mug_03' -> 'mug')."""
    name = str(object_id).strip().lower().replace("-", " ").replace("_", " ")
    words = [w for w in name.split() if not w.isdigit()]
    return " ".join(words) or "object"


def canonical_caption(action: str, object_name: str, hands: str) -> str:
    """Text2HOI canonical text, e.g. ``"Lift the mug with right hand."``."""
    base = verb_forms(action)[0]
    return f"{base.capitalize()} the {object_name} with {hand_phrase(hands)}."


Clause = Tuple[str, str]  # (verb, hands)
Template = Callable[[Sequence[Clause], str], str]


_PARTICLES = (" over", " up", " down")


def _vp(verb_form: str, target: str) -> str:
    """Verb phrase + object; a pronoun goes inside a phrasal verb ('hands it over')."""
    if target == "it" and verb_form.endswith(_PARTICLES):
        head, _, particle = verb_form.rpartition(" ")
        return f"{head} it {particle}"
    return f"{verb_form} {target}"


def _chain(parts: List[str], joiner: str = ", then ") -> str:
    return joiner.join(parts)


def _imperative(clauses: Sequence[Clause], obj: str) -> str:
    parts = []
    for i, (verb, hands) in enumerate(clauses):
        target = f"the {obj}" if i == 0 else "it"
        parts.append(f"{_vp(verb_forms(verb)[0], target)} with {hand_phrase(hands)}")
    text = _chain(parts)
    return text[0].upper() + text[1:] + "."


def _third_person(clauses: Sequence[Clause], obj: str) -> str:
    parts = []
    for i, (verb, hands) in enumerate(clauses):
        target = f"the {obj}" if i == 0 else "it"
        parts.append(f"{_vp(verb_forms(verb)[1], target)} with {_the_hand(hands)}")
    return "The person " + _chain(parts) + "."


def _participle(clauses: Sequence[Clause], obj: str) -> str:
    parts = []
    for i, (verb, hands) in enumerate(clauses):
        target = f"the {obj}" if i == 0 else "it"
        parts.append(f"{_vp(verb_forms(verb)[2], target)} with {_the_hand(hands)}")
    text = _chain(parts)
    return text[0].upper() + text[1:] + "."


def _passive(clauses: Sequence[Clause], obj: str) -> str:
    parts = [f"{verb_forms(v)[3]} with {_the_hand(h)}" for v, h in clauses]
    return f"The {obj} is " + _chain(parts) + "."


def _uses_hand(clauses: Sequence[Clause], obj: str) -> str:
    parts = []
    for i, (verb, hands) in enumerate(clauses):
        target = f"the {obj}" if i == 0 else "it"
        parts.append(f"{_the_hand(hands)} to {_vp(verb_forms(verb)[0], target)}")
    return "A person uses " + _chain(parts) + "."


def _someone_using(clauses: Sequence[Clause], obj: str) -> str:
    parts = []
    for i, (verb, hands) in enumerate(clauses):
        target = f"a {obj}" if i == 0 else "it"
        parts.append(f"{_vp(verb_forms(verb)[1], target)} using {_their_hand(hands)}")
    return "Someone " + _chain(parts, " and then ") + "."


def _hand_as_subject(clauses: Sequence[Clause], obj: str) -> str:
    parts = []
    for i, (verb, hands) in enumerate(clauses):
        target = f"the {obj}" if i == 0 else "it"
        third = verb_forms(verb)[1] if hands != "both" else verb_forms(verb)[0]
        parts.append(f"{_the_hand(hands)} {_vp(third, target)}")
    text = "First " + _chain(parts, ", and after that ") + "."
    return text


def _gets_done(clauses: Sequence[Clause], obj: str) -> str:
    parts = [f"{verb_forms(v)[3]} by {_the_hand(h)}" for v, h in clauses]
    return f"Here the {obj} gets " + _chain(parts, ", and next ") + "."


def _you_see(clauses: Sequence[Clause], obj: str) -> str:
    parts = []
    for i, (verb, hands) in enumerate(clauses):
        target = f"the {obj}" if i == 0 else "it"
        parts.append(f"{_vp(verb_forms(verb)[2], target)} ({hand_phrase(hands)})")
    return "A clip of someone " + _chain(parts, ", followed by ") + "."


TRAIN_TEMPLATES: Tuple[Template, ...] = (_imperative, _third_person, _participle, _passive,
                                         _uses_hand)
HELDOUT_TEMPLATES: Tuple[Template, ...] = (_someone_using, _hand_as_subject, _gets_done,
                                           _you_see)


def describe(clauses: Sequence[Clause], object_name: str,
             templates: Sequence[Template] = TRAIN_TEMPLATES) -> List[str]:
    """One caption per template for a chain of (verb, hands) clauses."""
    if not clauses:
        raise InvalidInput("need at least one (verb, hands) clause", "clauses")
    for verb, hands in clauses:
        verb_forms(verb)
        hand_phrase(hands)
    return [template(clauses, object_name) for template in templates]
