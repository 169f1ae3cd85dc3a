"""Instruction templates of the language model's tasks (training and held-out sets).

A prompt is text, and for the tasks that read motion, the HOI block follows it. Each
task has at least 20 training templates and a disjoint held-out set that no training
step sees (for measuring how the model takes instructions worded otherwise).
``{caption}`` is the motion's description; t2hoi may add a duration phrase
(``{seconds}``).
"""

from __future__ import annotations

from typing import Dict, Optional, Tuple

import numpy as np

from ...core.errors import InvalidInput

TASKS = ("t2hoi", "hoi2t", "predict", "interpolate", "hands")

_T2HOI_TRAIN = (
    "{caption}", "Generate a hand-object interaction: {caption}", "Show me this: {caption}",
    "Create the motion for: {caption}", "Animate the hands and the object. {caption}",
    "Make the hands do this: {caption}", "Produce HOI tokens for the description: {caption}",
    "Motion for the instruction \"{caption}\"", "Please perform: {caption}",
    "Synthesize a sequence where: {caption}", "Task: {caption} Generate the motion.",
    "How would the hands do this? {caption}", "Text to motion: {caption}",
    "Render the interaction described as: {caption}", "Plan the hand motion. {caption}",
    "I need a motion of this: {caption}", "Write the interaction tokens. {caption}",
    "Demonstrate: {caption}", "Give a hand-object sequence for: {caption}",
    "Act out the following. {caption}")
_T2HOI_HELDOUT = (
    "Could you generate the movement for this request: {caption}",
    "Here is a description, produce its motion. {caption}",
    "Simulate someone following this: {caption}",
    "Turn this sentence into hand motion: {caption}", "Motion please: {caption}")

_HOI2T_TRAIN = (
    "Describe the motion.", "What do the hands do?", "Caption this interaction.",
    "Explain what happens in this sequence.", "Write a caption for the motion.",
    "Describe the hand-object interaction.", "What is the person doing with the object?",
    "Summarize the motion in one sentence.", "Motion to text:",
    "Tell me what the hands are doing.", "Give a description of this HOI sequence.",
    "Which action is performed here?", "Narrate the interaction.",
    "What happens to the object?", "Label this motion.", "Describe these HOI tokens.",
    "Put the motion into words.", "What action do you see?",
    "Caption the hands and the object.", "Describe the demonstration.")
_HOI2T_HELDOUT = (
    "In a sentence, what is going on here?", "Translate this motion into language.",
    "Can you say what the hands did?", "Produce a short description of the clip.",
    "Explain the demonstrated manipulation.")

_PREDICT_TRAIN = (
    "Continue the motion.", "Predict what comes next.", "Complete the sequence.",
    "What happens after this?", "Extend the motion.", "Finish the interaction.",
    "Continue the hand-object interaction.", "Forecast the rest of the motion.",
    "Go on from here.", "Predict the following frames.", "Carry on the motion.",
    "Complete the rest of the clip.", "Keep the motion going.",
    "Generate the continuation.", "Predict the future motion.",
    "Continue these HOI tokens.", "What do the hands do next?",
    "Finish the motion that starts here.", "Extrapolate the sequence.",
    "Continue the demonstration.")
_PREDICT_HELDOUT = (
    "Given the beginning, produce the remainder.", "How does this movement go on?",
    "Complete what was started.", "Predict how the clip ends.",
    "Proceed with the manipulation.")

_INTERP_TRAIN = (
    "Fill in the missing motion.", "Complete the masked part.", "Interpolate the motion.",
    "Generate the middle of the sequence.", "In-between the two parts.",
    "Fill the gap in the interaction.", "What happens in between?",
    "Reconstruct the masked frames.", "Connect the start and the end.",
    "Fill in the blanks of the motion.", "Complete the hole in the sequence.",
    "Generate the missing tokens.", "Bridge the two motion parts.",
    "Infill the interaction.", "Produce the masked segment.",
    "Restore the middle part.", "Fill the masked HOI tokens.",
    "Generate the transition.", "Complete the interrupted motion.",
    "Recover the missing frames.")
_INTERP_HELDOUT = (
    "Join the beginning and the ending smoothly.", "Supply the absent middle.",
    "Work out the motion between these parts.", "Repair the gap.",
    "Create the frames that were removed.")

_HANDS_TRAIN = (
    "Generate the hands for this object motion.", "Add hands to the object motion.",
    "Which hand motion moves the object like this?", "Predict the hands.",
    "Complete the hands.", "Fill in the hand tokens.", "Animate hands that move the object.",
    "Produce the hand motion for the object trajectory.", "Add the grasp.",
    "How do the hands move this object?", "Hands from object motion.",
    "Give the hands that cause this object motion.", "Synthesize the hand motion.",
    "Fill the masked hands.", "Generate hand poses for the moving object.",
    "Reconstruct the hands.", "Make hands that carry out this object motion.",
    "Complete the interaction with hands.", "Create the hand part of the sequence.",
    "Infer the hands.")
_HANDS_HELDOUT = (
    "The object moves like this; supply the hands.", "Recover who holds the object and how.",
    "Work out the hand motion behind it.", "Provide hands for this trajectory.",
    "Explain the object motion with hands.")

_DURATION = (" It takes {seconds} seconds.", " Make it {seconds} seconds long.",
             " Duration: {seconds} s.", " ({seconds} seconds)", " over {seconds} seconds",
             " in {seconds} seconds.", " Length {seconds} s.")
_DURATION_HELDOUT = (" Let it last {seconds} seconds.", " for {seconds} seconds")

TEMPLATES: Dict[str, Tuple[Tuple[str, ...], Tuple[str, ...]]] = {
    "t2hoi": (_T2HOI_TRAIN, _T2HOI_HELDOUT), "hoi2t": (_HOI2T_TRAIN, _HOI2T_HELDOUT),
    "predict": (_PREDICT_TRAIN, _PREDICT_HELDOUT),
    "interpolate": (_INTERP_TRAIN, _INTERP_HELDOUT), "hands": (_HANDS_TRAIN, _HANDS_HELDOUT)}


def templates(task: str, heldout: bool = False) -> Tuple[str, ...]:
    """Templates of ``task`` (the held-out set when ``heldout``)."""
    if task not in TEMPLATES:
        raise InvalidInput(f"must be one of {TASKS}, got {task!r}", "task")
    return TEMPLATES[task][1 if heldout else 0]


def seconds_text(seconds: float) -> str:
    """Duration as written in prompts: '6', '6.5'."""
    value = round(float(seconds) * 2) / 2
    return f"{value:g}"


Prompt = Tuple[str, ...]


def instruction(task: str, caption: str = "", seconds: Optional[float] = None,
                rng: Optional[np.random.Generator] = None, heldout: bool = False,
                template: Optional[int] = None) -> Prompt:
    """Build one prompt as its parts: template text, caption, template text, duration.

    A template of ``task`` is drawn with ``rng`` (else the first, which for t2hoi is the
    caption alone). The caption is appended to templates that do not take it (completion
    with a description); ``seconds`` adds a duration phrase. The parts are read one by
    one (each is cached by the pretrained prompt reader), empty ones left out; joined
    with spaces they are the prompt as written.
    """
    pool = templates(task, heldout)
    index = template if template is not None else (int(rng.integers(len(pool))) if rng
                                                   is not None else 0)
    text = pool[index % len(pool)]
    before, found, after = text.partition("{caption}")
    if not found:
        before, after = text, ""
    parts = [before.strip(), caption.strip(), after.strip()]
    if seconds is not None:
        phrases = _DURATION_HELDOUT if heldout else _DURATION
        phrase = phrases[int(rng.integers(len(phrases))) if rng is not None else 0]
        parts.append(phrase.replace("{seconds}", seconds_text(seconds)).strip())
    return tuple(p for p in parts if p)


UNCONDITIONAL_TEMPLATE = 1  # "Generate a hand-object interaction:" without its caption


def unconditional(seconds: Optional[float] = None, rng: Optional[np.random.Generator] = None
                  ) -> Prompt:
    """Return the text-to-HOI prompt without its caption (classifier-free guidance).

    Training drops captions to this prompt (``train.prompt_dropout``) so that the model
    learns the motion prior alone; decoding contrasts it with the full prompt. A template
    that has words besides the caption keeps the encoder input non-empty; the duration
    phrase stays, so guidance strengthens the caption only.
    """
    return instruction("t2hoi", "", seconds, rng, template=UNCONDITIONAL_TEMPLATE)


def prompt_text(prompt: Prompt) -> str:
    """Join a prompt's parts into one string."""
    return " ".join(prompt)


def all_template_text() -> list:
    """Every training template and duration phrase (for the text vocabulary)."""
    out = [t.replace("{caption}", "") for task in TASKS for t in templates(task)]
    out += [p.replace("{seconds}", str(s)) for p in _DURATION for s in (2, 4.5, 6, 8, 10, 12)]
    return out
