"""Text -> HOI, HOI -> text and completion over a language-model directory.

:class:`LanguageRuntime` joins the language model (onnxruntime when its graphs were
exported, else torch) and the tokenizer whose codes it speaks (``tokenizer`` of its
config, beside the model directory). Every generated span decodes: the grammar allows
only hand codes in hand slots, object codes in object slots, whole triplets and one
``<HOI>`` span. Sequences longer than one window (``model.max_steps`` steps) are
generated window by window: each next window continues the last quarter of the
previous one through the prediction task, with the same description.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Sequence

import numpy as np

from ...core.errors import MODEL_ERROR, HOIError, InvalidInput
from ...core.sequence import (LEFT, OBJECT, RIGHT, HOISequence, acting_sides,
                              labelled_contact)
from ...data.captions import object_display_name
from ..attach import (AttachConfig, attach_hands, label_contacts, unheld_seconds,
                      unreachable_seconds)
from .checkpoint import is_lm_dir, read_lm_config
from .clause_reader import ClauseReader, template_of
from .completion_join import join_to_given
from .data import kept_steps
from .decode import OnnxLM, TorchLM
from .durations import duration_in_text
from .export import LM_ONNX_FILES
from .grammar import Grammar, hoi_span
from .hand_plan import PLANS, HandPlanReader, stated_plan
from .model import DecodingConfig, LMConfig, check_guidance
from .prompts import instruction, unconditional
from .step_motion import step_motion
from .verb_plan import VerbReader, read_verbs, verbs_missed
from .vocab import HOIVocab

MAX_TEXT_CHARS = 1000
# Candidates whose object goes unheld longer than this (s; the robot gate's
# unsupported_object limit) rank after those that do not (``_ranked_candidates``).
UNHELD_SLACK_S = 0.2
# A planned hand that touches the object for less than this (s) has not acted.
ACTING_MIN_S = 0.25
MAX_SECONDS = 60.0  # longest request (sliding windows past model.max_steps)
COMPLETION_MODES = ("predict", "interpolate", "hands")
FPS = 30.0
MAX_CANDIDATES = 16  # candidates per kept sample
MAX_DRAWN = 64  # samples x candidates: the most sequences one batch draws


@dataclass
class Sampling:
    """How tokens are drawn (temperature 0: greedy)."""

    temperature: float = 1.0
    top_k: int = 0
    top_p: float = 1.0
    seed: int = 0
    guidance: Optional[float] = None  # text-to-HOI guidance scale; None: the model's own

    def check(self) -> "Sampling":
        """Validate; InvalidInput names the field."""
        if self.guidance is not None:
            check_guidance(self.guidance, "guidance")
        if not np.isfinite(self.temperature) or not 0 <= self.temperature <= 10:
            raise InvalidInput(f"must be in [0, 10], got {self.temperature}", "temperature")
        if not isinstance(self.top_k, (int, np.integer)) or self.top_k < 0:
            raise InvalidInput(f"must be a non-negative integer, got {self.top_k}", "top_k")
        if not np.isfinite(self.top_p) or not 0 < self.top_p <= 1:
            raise InvalidInput(f"must be in (0, 1], got {self.top_p}", "top_p")
        return self


def check_text(text: Any, field: str = "text", allow_empty: bool = False) -> str:
    """Return a prompt as a whitespace-normalised string of at most MAX_TEXT_CHARS."""
    if not isinstance(text, str):
        raise InvalidInput(f"must be a string, got {type(text).__name__}", field)
    text = " ".join(text.split())
    if not text and not allow_empty:
        raise InvalidInput("is empty", field)
    if len(text) > MAX_TEXT_CHARS:
        raise InvalidInput(f"has {len(text)} characters; the limit is {MAX_TEXT_CHARS}", field)
    return text


def _count(value: Any, field: str, high: int) -> int:
    """Return an integer in 1..high; InvalidInput naming ``field`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or not 1 <= value <= high:
        raise InvalidInput(f"must be an integer in 1..{high}, got {value!r}", field)
    return int(value)


def idle_hands(seq: HOISequence, sides: Sequence[str], min_s: float) -> int:
    """How many hands of ``sides`` are labelled in contact for less than ``min_s`` seconds."""
    need = float(min_s) * float(seq.fps)
    return sum(int(labelled_contact(seq, (side,)).sum() < need) for side in sides)


def _per_sample(callback: Callable[[int, int], None], candidates: int
                ) -> Callable[[int, int], None]:
    """Wrap a token callback so that candidate ``k`` reports as sample ``k // candidates``."""
    return lambda row, token: callback(row // candidates, token)


class LanguageRuntime:
    """A loaded language model + its tokenizer (thread-compatible, not thread-safe)."""

    def __init__(self, lm_dir: str, tokenizer_dir: Optional[str] = None,
                 backend: str = "auto", threads: Optional[int] = None) -> None:
        from ..runtime import TokenizerRuntime
        if backend not in ("auto", "onnx", "torch"):
            raise InvalidInput(f"must be auto, onnx or torch, got {backend!r}", "backend")
        if not is_lm_dir(lm_dir):
            raise HOIError(f"{lm_dir} holds no language model", "language_model", MODEL_ERROR)
        self.directory = lm_dir
        self.doc = read_lm_config(lm_dir)
        self.cfg = LMConfig.from_dict(self.doc.get("model"))
        self.vocab = HOIVocab.load(lm_dir)
        tok = tokenizer_dir or os.path.join(os.path.dirname(os.path.normpath(lm_dir)),
                                            str(self.doc.get("tokenizer") or "tokenizer"))
        self.tokenizer = TokenizerRuntime(tok, threads=threads)
        lay = self.tokenizer.layout
        if (lay.hand_codes, lay.object_codes) != (self.vocab.layout.hand_codes,
                                                  self.vocab.layout.object_codes):
            raise HOIError(f"the tokenizer in {tok} has other codebooks than the language "
                           "model was trained on", "tokenizer", MODEL_ERROR)
        have_onnx = all(os.path.isfile(os.path.join(lm_dir, f)) for f in LM_ONNX_FILES)
        if backend == "onnx" and not have_onnx:
            raise HOIError(f"{lm_dir} has no ONNX graphs; run `hoigpt export lm`",
                           LM_ONNX_FILES[0], MODEL_ERROR)
        if backend == "torch" or not have_onnx:
            from .checkpoint import load_lm_dir
            self.lm = TorchLM(load_lm_dir(lm_dir)[0], self.cfg, self.vocab)
        else:
            self.lm = OnnxLM(lm_dir, self.cfg, self.vocab, threads)
        self.frames_per_step = self.tokenizer.config.downsample
        self.attach_config = AttachConfig.from_dict(self.doc.get("attach"))
        self.decoding = DecodingConfig.from_dict(self.doc.get("decoding"))
        self.last_attach_report: Optional[dict] = None
        self.last_hand_plans: List[Optional[str]] = []  # per sample of text_to_codes
        self.hand_reader = HandPlanReader.load(lm_dir, self.vocab.layout.hand_codes)
        self.clause_reader = ClauseReader.load(lm_dir, self.vocab.layout.hand_codes,
                                               self.vocab.layout.object_codes)
        self.verb_reader = VerbReader.load(lm_dir)

    @property
    def backend(self) -> str:
        """``onnxruntime`` or ``torch``."""
        return self.lm.name

    # ------------------------------------------------------------ tokens
    def steps_for(self, duration: Optional[float]) -> Optional[int]:
        """Token steps of a duration in seconds (None: the model decides)."""
        if duration is None:
            return None
        try:
            seconds = float(duration)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"must be a number of seconds, got {duration!r}",
                               "duration") from exc
        if not np.isfinite(seconds) or not 0 < seconds <= MAX_SECONDS:
            raise InvalidInput(f"must be in (0, {MAX_SECONDS:g}] s, got {duration!r}",
                               "duration")
        return max(1, int(round(seconds * FPS / self.frames_per_step)))

    def _codes(self, ids: Sequence[int]) -> np.ndarray:
        streams = self.vocab.layout.unflatten(hoi_span(self.vocab, ids))
        return np.stack([streams[k] for k in self.vocab.layout.keys], axis=1)

    def _hoi_ids(self, codes: np.ndarray, wrap: bool = True) -> List[int]:
        keys = self.vocab.layout.keys
        return self.vocab.layout.flatten({k: codes[:, i] for i, k in enumerate(keys)}, wrap)

    def guidance_of(self, sampling: Sampling) -> float:
        """Return the guidance scale a request decodes with (its own, else the model's)."""
        return self.decoding.guidance_scale if sampling.guidance is None \
            else float(sampling.guidance)

    def _run(self, text: str, ids: Sequence[int], grammars: List[Grammar], sampling: Sampling,
             callback: Optional[Callable[[int, int], None]] = None,
             should_stop: Optional[Callable[[], bool]] = None,
             unconditional: Optional[Sequence[str]] = None) -> List[List[int]]:
        """Decode ``grammars``' samples; with ``unconditional``, guided by the request's scale."""
        longest = max(3 * g.max_steps + 3 + g.plan if g.mode == "hoi" else g.max_text + 1
                      for g in grammars)
        guidance = self.guidance_of(sampling) if unconditional is not None else 1.0
        return self.lm.generate(text, ids, grammars, sampling.seed, sampling.temperature,
                                sampling.top_k, sampling.top_p, longest, callback,
                                should_stop, guidance, unconditional)

    def text_to_codes(self, text: str, steps: Optional[int], num_samples: int,
                      sampling: Sampling, callback=None, should_stop=None,
                      hand_plan: Optional[str] = None) -> List[np.ndarray]:
        """(W, 3) code arrays of ``num_samples`` generations from ``text``.

        ``hand_plan`` ("left", "right", "both", see :meth:`read_hand_plan`) pins the plan
        token of a vocabulary with plan tokens, and with the model's hand-plan reader
        keeps the hand a one-hand plan leaves out on its resting codes. With ``steps``
        None the model ends each sample where it likes, but not before
        ``decoding.min_seconds``.
        """
        window = self.cfg.max_steps
        first = min(steps, window) if steps else None
        seconds = first * self.frames_per_step / FPS if first else None
        resting = self.hand_reader.resting_slots(hand_plan) if self.hand_reader else None
        pinned = hand_plan if self.vocab.hand_plan else None
        floor = min(window, self.steps_for(self.decoding.min_seconds)) \
            if self.decoding.min_seconds > 0 else 1
        grammars = [Grammar(self.vocab, "hoi", first or floor, first or window,
                            plan=self.vocab.hand_plan, plan_hands=pinned, resting=resting)
                    for _ in range(num_samples)]
        prompt = instruction("t2hoi", text, seconds)
        runs = self._run(prompt, [], grammars, sampling, callback, should_stop,
                         unconditional(seconds))
        # the hand plan each sample stated (a vocabulary with plan tokens), else None
        self.last_hand_plans = [self.vocab.plan_of(r[0]) if r else None for r in runs]
        out = [self._codes(r) for r in runs]
        while steps and len(out[0]) < steps:
            if should_stop is not None and should_stop():
                break
            out = [self._continue(c, text, steps, sampling, callback, should_stop) for c in out]
        return out

    def _continue(self, codes: np.ndarray, text: str, steps: int, sampling: Sampling,
                  callback=None, should_stop=None) -> np.ndarray:
        window = self.cfg.max_steps
        context = codes[-max(1, window // 4):]
        more = min(steps - len(codes), window - len(context))
        grammar = Grammar(self.vocab, "hoi", more, more)
        # the prediction task was trained with and without a description: its guidance
        row = self._run(instruction("predict", text), self._hoi_ids(context), [grammar],
                        dataclasses.replace(sampling, seed=sampling.seed + len(codes)),
                        callback, should_stop, instruction("predict"))[0]
        return np.concatenate([codes, self._codes(row)])

    def codes_to_text(self, codes: np.ndarray) -> str:
        """Greedy caption of (W, 3) codes."""
        window = codes[:self.cfg.max_steps]
        row = self._run(instruction("hoi2t"), self._hoi_ids(window),
                        [Grammar(self.vocab, "text", max_text=64)], Sampling(0.0))[0]
        text = self.vocab.decode_text(row)
        return text[:1].upper() + text[1:] if text else text

    def known_frames(self, num_frames: int, mode: str) -> np.ndarray:
        """(T,) bool: the frames :meth:`complete` keeps for ``mode`` (the rest it makes).

        ``predict`` keeps the first 20% of the token steps, ``interpolate`` the first and
        last 25%, ``hands`` keeps the object's motion in every frame and makes the hands
        of all of them (no frame is kept whole).
        """
        if mode not in COMPLETION_MODES:
            raise InvalidInput(f"must be one of {COMPLETION_MODES}, got {mode!r}", "mode")
        step = self.frames_per_step
        w = -(-int(num_frames) // step)
        head, tail = kept_steps(w, mode)
        known = np.zeros(int(num_frames), dtype=bool)
        known[:head * step] = True
        if tail:
            known[(w - tail) * step:] = True
        return known

    def complete_codes(self, codes: np.ndarray, mode: str, sampling: Sampling,
                       text: str = "") -> np.ndarray:
        """Completed (W, 3) codes of the same length (see :meth:`complete`)."""
        w = len(codes)
        if mode == "predict":
            given = kept_steps(w, mode)[0]
            grammar = Grammar(self.vocab, "hoi", w - given, w - given)
            row = self._run(instruction("predict", text), self._hoi_ids(codes[:given]),
                            [grammar], sampling)[0]
            return np.concatenate([codes[:given], self._codes(row)])
        if mode == "interpolate":
            keep = kept_steps(w, mode)[0]
            middle = w - 2 * keep
            lay = self.vocab.layout
            ids = ([lay.hoi_start] + self._hoi_ids(codes[:keep], False)
                   + [lay.mask] * (3 * middle) + self._hoi_ids(codes[-keep:], False)
                   + [lay.hoi_end])
            grammar = Grammar(self.vocab, "hoi", middle, middle)
            row = self._run(instruction("interpolate", text), ids, [grammar], sampling)[0]
            return np.concatenate([codes[:keep], self._codes(row), codes[-keep:]])
        ids = self._hoi_ids(codes)
        lay = self.vocab.layout
        masked = [ids[0]] + [lay.mask if k % 3 != 2 else t
                             for k, t in enumerate(ids[1:-1])] + [ids[-1]]
        grammar = Grammar(self.vocab, "hoi", w, w, object_codes=codes[:, 2])
        return self._codes(self._run(instruction("hands", text), masked, [grammar],
                                     sampling)[0])

    # --------------------------------------------------------- sequences
    def decode(self, codes: np.ndarray, obj: Any, num_frames: Optional[int] = None,
               seed: int = 0, refine: Optional[bool] = None,
               attach: Optional[bool] = None, hands: Optional[str] = None) -> HOISequence:
        """Codes -> HOISequence on ``obj``'s point cloud (an ``ObjectModel``).

        ``refine``: the tokenizer's penetration refinement (None: the tokenizer's
        default); ``attach``: hands onto the moving object and contact labels
        (:mod:`..attach`; None: ``attach.enabled`` of the model's config, default on);
        ``hands`` ("left", "right"; None or "both": both) the hands attached.
        """
        return self.finished(self._plain_decode(codes, obj, num_frames, seed), obj, refine,
                             attach, hands)

    def _plain_decode(self, codes: np.ndarray, obj: Any, num_frames: Optional[int] = None,
                      seed: int = 0) -> HOISequence:
        """Codes -> HOISequence as the tokenizer decodes it (no refinement, no attachment)."""
        points, normals = obj.sample_surface(self.tokenizer.config.num_points, seed=seed)
        tokens = {k: codes[:, i] for i, k in enumerate(self.tokenizer.token_keys)}
        total = len(codes) * self.frames_per_step
        return self.tokenizer.decode(tokens, points, normals, min(num_frames or total, total),
                                     FPS, obj.id, refine=False)

    def finished(self, seq: HOISequence, obj: Any, refine: Optional[bool] = None,
                 attach: Optional[bool] = None, hands: Optional[str] = None,
                 settle: bool = True) -> HOISequence:
        """Refine and attach a plain decode as :meth:`decode` does; ``obj``'s spec in meta.

        ``settle`` (default) refines the attached hands once more (:meth:`settled`); the
        candidate ranking skips it (it reads the labels, which settling barely changes,
        and only the kept candidates need it).
        """
        seq = self.attached(self.tokenizer.refined(seq, refine), obj, attach, hands)
        if settle:
            seq = self.settled(seq, obj, refine, attach)
        seq.meta["object_spec"] = obj.spec()
        return seq

    def settled(self, seq: HOISequence, obj: Any, refine: Optional[bool] = None,
                attach: Optional[bool] = None) -> HOISequence:
        """``seq`` (refined, then attached) with its hands refined out of the object again.

        Attaching moves whole hands onto the surface (a sample 2 mm in, pulls of up to
        ``max_reach_m``), which drives other parts of a hand that wraps the object into it
        (on the paraphrase prompts a median 9 mm at the 95th percentile of the frames for
        samples the robot gate refused for penetration); the refinement pushes them out
        and the contacts are labelled again. Nothing to do unless both steps are on.
        """
        refine_on = self.tokenizer.refine_config.enabled if refine is None else refine
        attach_on = self.attach_config.enabled if attach is None else attach
        if not (refine_on and attach_on) or seq.object_normals is None:
            return seq
        report = self.tokenizer.last_refine_report
        out = self.tokenizer.refined(seq, True)  # a copy, meta included
        self.tokenizer.last_refine_report = report  # the first refinement's, as documented
        out.contact = label_contacts(out, obj, self.attach_config.contact_distance_m)
        return out

    def attached(self, seq: HOISequence, obj: Any, attach: Optional[bool] = None,
                 hands: Optional[str] = None) -> HOISequence:
        """``seq`` with its hands (``hands``, see :meth:`decode`) attached to ``obj``."""
        self.last_attach_report = None
        if not (self.attach_config.enabled if attach is None else attach):
            return seq
        seq, self.last_attach_report = attach_hands(seq, obj, self.attach_config,
                                                    acting_sides(hands))
        return seq

    def sequence_codes(self, seq: HOISequence) -> np.ndarray:
        """(W, 3) codes of an HOI sequence."""
        tokens = self.tokenizer.encode(seq)
        return np.stack([tokens[k] for k in self.tokenizer.token_keys], axis=1)

    def generate(self, text: str, obj: Any, duration: Optional[float] = None,
                 num_samples: int = 1, sampling: Optional[Sampling] = None,
                 callback=None, should_stop=None, candidates: int = 1,
                 hand_plan: Optional[str] = None) -> List[HOISequence]:
        """``num_samples`` HOI sequences for ``text`` with the object ``obj``.

        ``duration`` (s) None takes the one duration ``text`` states, if any
        (:meth:`read_duration`; the sequences are then exactly that long), else the model
        decides. ``candidates`` > 1 draws that many sequences per kept one, all in one
        batch, and keeps the ``num_samples`` the robot gate is likeliest to pass
        (:meth:`_ranked_candidates`): the model's diversity used against its samples
        whose object floats, at the cost of one batched draw, a plain decode per
        candidate and the refinement and attachment of as many as the ranking needs.
        ``callback(sample, token_id)`` counts candidate ``k``'s tokens for sample
        ``k // candidates`` (every drawn token is reported once). Each sequence's ``meta``
        has ``sample``, ``seed``, ``duration_source`` ("request", "text" or "model")
        and, with candidates, ``candidate`` (its index in the draw), ``unheld_s`` and
        ``unreachable_s``.
        """
        text = check_text(text)
        sampling = (sampling or Sampling()).check()
        num_samples = _count(num_samples, "num_samples", 16)
        candidates = _count(candidates, "candidates", MAX_CANDIDATES)
        if num_samples * candidates > MAX_DRAWN:
            raise InvalidInput(f"num_samples x candidates is {num_samples * candidates}, more "
                               f"than {MAX_DRAWN}", "candidates")
        duration, duration_source = self.read_duration(text, duration)
        steps = self.steps_for(duration)
        frames = max(1, int(round(float(duration) * FPS))) if duration is not None else None
        plan, source, confidence = self.read_hand_plan(text, hand_plan)
        per_sample = callback
        if callback is not None and candidates > 1:
            per_sample = _per_sample(callback, candidates)
        codes = self.text_to_codes(text, steps, num_samples * candidates, sampling, per_sample,
                                   should_stop, plan)
        verbs = read_verbs(self.verb_reader, text, obj.id) if candidates > 1 else []
        chosen = self._ranked_candidates(codes, obj, frames, num_samples, plan, verbs) \
            if candidates > 1 else [(k, None, None) for k in range(num_samples)]
        out = []
        for k, (index, ranking, done) in enumerate(chosen):
            seq = self.decode(codes[index], obj, frames, hands=plan) if done is None \
                else self.settled(done, obj)
            seq.captions = [text]
            seq.meta.update(prompt=text, sample=k, seed=sampling.seed,
                            duration_source=duration_source)
            if ranking is not None:
                seq.meta.update(candidate=index, verb_plan=[v or "" for v in verbs],
                                **ranking)
            stated = plan or self.last_hand_plans[index]
            if stated is not None:
                seq.meta.update(hand_plan=stated, hand_plan_source=source)
                if confidence is not None:
                    seq.meta["hand_plan_p"] = confidence
            out.append(seq)
        return out

    def read_duration(self, text: str, given: Optional[float] = None) -> tuple:
        """``(seconds, source)``: the request's ``given`` duration, else the one in ``text``.

        Source "request", "text" (:func:`.durations.duration_in_text`: one stated
        duration, such as "for 10 seconds") or "model" (None: the model decides).
        """
        if given is not None:
            return given, "request"
        stated = duration_in_text(text)
        if stated is None:
            return None, "model"
        if stated > MAX_SECONDS:
            raise InvalidInput(f"asks for {stated:g} s; a sequence lasts at most "
                               f"{MAX_SECONDS:g} s", "text")
        return stated, "text"

    def read_hand_plan(self, text: str, given: Optional[str] = None
                       ) -> tuple:
        """``(plan, source, probability)`` of the hands that act for ``text``.

        ``given`` ("left", "right", "both") is used as it is (source "request"); else the
        side words of the prompt (:func:`~.hand_plan.stated_plan`, source "words",
        probability 1), else the model's hand-plan reader reads it (source "reader", with
        its probability; ``(None, "model", p)`` when it is unsure); without a reader the
        model decides (``(None, "model", None)``): the plan needs the reader's resting
        codes.
        """
        if given is not None:
            if given not in PLANS:
                raise InvalidInput(f"must be one of {PLANS}, got {given!r}", "hand_plan")
            return given, "request", None
        if self.hand_reader is None:
            return None, "model", None
        stated = stated_plan(text)
        if stated is not None:
            return stated, "words", 1.0
        plan, p = self.hand_reader.read(text)  # the process-wide MiniLM
        return plan, ("reader" if plan else "model"), p

    def _ranked_candidates(self, codes: List[np.ndarray], obj: Any, frames: Optional[int],
                           count: int, hands: Optional[str] = None,
                           verbs: Sequence[Optional[str]] = ()) -> List[tuple]:
        """``(index, ranking, sequence)`` of the ``count`` candidates that best do as asked.

        Candidates are decoded as :meth:`decode` does (refined, the acting ``hands``
        attached) as far as the ranking needs. First come those whose motion shows every
        one of ``verbs`` (the prompt's, :func:`~.verb_plan.read_verbs`; ``verbs_missed``:
        how many it does not, :func:`~.verb_plan.verbs_missed`): a plan that does not do
        what was asked is of no use, however well held. Among equals first come those
        whose object goes unheld
        (moving with no hand labelled in contact) for at most :data:`UNHELD_SLACK_S`, the
        robot gate's ``unsupported_object`` limit (:func:`~..attach.unheld_seconds`);
        among them, the shortest stretch with the object moving out of every acting
        hand's reach on the plain decode (:func:`~..attach.unreachable_seconds`: a
        floating object), then the drawing order. With a stated plan (``hands`` not None)
        a held candidate in which a planned hand touches the object for less than
        :data:`ACTING_MIN_S` (``idle_hands``: how many) comes after the held ones in which
        every planned hand acts. ``ranking`` holds ``unheld_s``, ``unreachable_s``,
        ``idle_hands`` and ``verbs_missed``.
        """
        sides = acting_sides(hands)
        planned = sides if hands is not None else ()
        plain = [self._plain_decode(c, obj, frames) for c in codes]
        unreachable = [unreachable_seconds(seq, obj, self.attach_config, sides) for seq in plain]
        by_reach = sorted(range(len(codes)), key=lambda k: (unreachable[k], k))
        done: dict = {}
        unheld: dict = {}
        idle: dict = {}
        missed: dict = {}
        complete = 0
        # Finished in reach order: once ``count`` held ones with every planned hand acting
        # are found, nothing later in reach order can come before them, so the rest need
        # no refinement or attachment; else every candidate has been finished.
        for k in by_reach:
            done[k] = self.finished(plain[k], obj, hands=hands, settle=False)
            unheld[k] = unheld_seconds(done[k], self.attach_config, sides)
            idle[k] = idle_hands(done[k], planned, ACTING_MIN_S)
            missed[k] = verbs_missed(done[k], verbs)
            complete += unheld[k] <= UNHELD_SLACK_S and idle[k] == 0 and missed[k] == 0
            if complete == count:
                break
        rank = {k: (missed[k], unheld[k] > UNHELD_SLACK_S,
                    unheld[k] <= UNHELD_SLACK_S and idle[k] > 0, i)
                for i, k in enumerate(by_reach) if k in done}
        order = (sorted(rank, key=rank.get) + [k for k in by_reach if k not in done])[:count]
        return [(k, dict(unheld_s=float(unheld[k]), unreachable_s=float(unreachable[k]),
                         idle_hands=int(idle[k]), verbs_missed=int(missed[k])), done[k])
                for k in order]

    def caption(self, seq: HOISequence) -> str:
        """Caption ``seq``: the clause reader's content in the words of the greedy caption.

        With a clause reader (:mod:`.clause_reader`, ``clause_reader.npz``) the caption names
        the (verb, hands) clauses it reads from the HOI codes (and the sequence's motion at
        full frame rate, :mod:`.step_motion`, for a reader fitted with it) and the object
        noun, in the training template the language model's greedy caption follows; without
        one, or when it reads no action, the greedy caption itself.
        """
        codes = self.sequence_codes(seq)
        written = self.codes_to_text(codes)
        clauses = []
        if self.clause_reader is not None:
            motion = (step_motion(seq.features(), seq.fps, len(codes), self.frames_per_step)
                      if self.clause_reader.motion_width else None)
            clauses = self.clause_reader.read(codes, motion)
        if not clauses:
            return written
        return template_of(written)(clauses, object_display_name(seq.object_id))

    def _joined(self, seq: HOISequence, out: HOISequence, mode: str) -> HOISequence:
        """``out`` with ``seq``'s given frames (their contact too) and its spans joined.

        (:mod:`.completion_join`; in ``hands`` the object's motion is the given one.)
        """
        given = seq.features()
        frames = out.features().astype(np.float64)
        if mode == "hands":
            frames[:, OBJECT] = given[:, OBJECT]
            known = np.zeros(seq.num_frames, bool)
        else:
            known = self.known_frames(seq.num_frames, mode)
            frames = join_to_given(given, frames, known, seq.fps)
        contact = out.contact.copy()
        contact[known] = seq.contact[known]
        return dataclasses.replace(out, left=frames[:, LEFT], right=frames[:, RIGHT],
                                   object=frames[:, OBJECT], contact=contact)

    def complete(self, seq: HOISequence, mode: str, sampling: Optional[Sampling] = None,
                 text: str = "", obj: Any = None) -> HOISequence:
        """Complete ``seq`` (the result has its length).

        ``predict`` keeps the first 20% and predicts the rest; ``interpolate`` keeps the
        first and last 25% and fills the middle; ``hands`` keeps the object's motion and
        generates the hands. With ``obj`` (the sequence's ``ObjectModel``) the hands are
        attached to it and contact labelled, as in :meth:`decode`.
        """
        if mode not in COMPLETION_MODES:
            raise InvalidInput(f"must be one of {COMPLETION_MODES}, got {mode!r}", "mode")
        sampling = (sampling or Sampling()).check()
        text = check_text(text, allow_empty=True)
        codes = self.sequence_codes(seq)
        need = {"predict": 2, "interpolate": 3, "hands": 1}[mode]
        if len(codes) < need:
            raise InvalidInput(f"needs at least {need * self.frames_per_step} frames for "
                               f"{mode}, got {seq.num_frames}", "sequence")
        if len(codes) > self.cfg.max_steps:
            raise InvalidInput(f"has {seq.num_frames} frames; completion reads at most "
                               f"{self.cfg.max_steps * self.frames_per_step}", "sequence")
        done = self.complete_codes(codes, mode, sampling, text)
        tokens = {k: done[:, i] for i, k in enumerate(self.tokenizer.token_keys)}
        out = self.tokenizer.decode(tokens, seq.object_points, seq.object_normals,
                                    seq.num_frames, seq.fps, seq.object_id,
                                    hand_scale=seq.hand_scale)
        out = self._joined(seq, out, mode)
        if obj is not None:
            out = self._joined(seq, self.settled(self.attached(out, obj), obj),
                               mode)  # attaching moves hands
        out.meta = dict(seq.meta, completion=mode)
        out.captions = list(seq.captions)
        return out
