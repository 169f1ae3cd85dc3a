"""The language model: vocabulary, prompts, grammar, training, ONNX vs torch, runtime."""

import json
import os
import re

import numpy as np
import pytest
import yaml

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.models.lm import prompts
from hoigpt_ros.models.lm.data import ExampleMaker, build_token_corpus, load_token_corpus
from hoigpt_ros.models.lm.decode import sample_next
from hoigpt_ros.models.lm.grammar import Grammar, hoi_span
from hoigpt_ros.models.lm.train import load_lm_config, train_lm
from hoigpt_ros.models.lm.vocab import HOIVocab, build_vocab
from hoigpt_ros.models.tokens import TokenLayout

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("one_thread")]

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TOKENIZER = os.path.join(REPO, "models", "default", "tokenizer")
TINY = os.path.join(REPO, "config", "lm", "tiny.yaml")


@pytest.fixture(scope="module")
def token_corpus(tmp_path_factory):
    """Four procedural sequences, written as a corpus and tokenized with the default.

    The token corpus holds the step motion of its sequences too (for clause readers).
    """
    from hoigpt_ros.data.corpus_io import write_corpus
    from hoigpt_ros.data.procedural import generate_sequence
    from hoigpt_ros.models.lm.step_motion import write_corpus_motion
    root = tmp_path_factory.mktemp("lm")
    seqs = []
    for i in range(4):
        seq = generate_sequence(i)
        seq.meta["split"] = "train" if i < 3 else "val"
        seqs.append(seq)
    write_corpus(seqs, str(root / "corpus"))
    build_token_corpus(str(root / "corpus"), TOKENIZER, str(root / "tokens"), progress=False)
    write_corpus_motion(str(root / "corpus"), str(root / "tokens"), progress=False)
    return str(root / "tokens")


@pytest.fixture(scope="module")
def tiny_lm(token_corpus, tmp_path_factory):
    """A tiny trained LM beside a copy-free link to the default tokenizer, exported."""
    from hoigpt_ros.models.lm.checkpoint import load_lm_dir
    from hoigpt_ros.models.lm.export import export_lm
    out = str(tmp_path_factory.mktemp("run") / "language_model")
    train_lm(load_lm_config(TINY), out, token_corpus, progress=False)
    export_lm(load_lm_dir(out)[0], out)
    return out


def _runtime(directory, backend):
    from hoigpt_ros.models.lm.runtime import LanguageRuntime
    return LanguageRuntime(directory, TOKENIZER, backend=backend)


# ------------------------------------------------------------------ prompts
def test_every_task_has_twenty_training_templates_and_disjoint_heldout_ones():
    for task in prompts.TASKS:
        train, held = prompts.templates(task), prompts.templates(task, heldout=True)
        assert len(train) >= 20 and len(held) >= 5
        assert not set(train) & set(held)


def test_instruction_parts_join_to_the_prompt_with_its_duration():
    parts = prompts.instruction("t2hoi", "Lift the mug with right hand.", 6.2)
    assert parts == ("Lift the mug with right hand.", "It takes 6 seconds.")
    parts = prompts.instruction("hoi2t", template=1)
    assert prompts.prompt_text(parts) == prompts.templates("hoi2t")[1]


def test_paraphrase_set_avoids_every_training_verb_form():
    with open(os.path.join(REPO, "config", "lm", "paraphrases.yaml"), encoding="utf-8") as fh:
        items = yaml.safe_load(fh)["items"]
    assert len(items) >= 100
    from hoigpt_ros.data.captions import verb_forms
    from hoigpt_ros.data.procedural import VERBS
    forms = {w for v in VERBS for form in verb_forms(v) for w in form.split()}
    # particles, and "hand"/"handed" alone ("left-handed"); "hand(s/ed) over" is checked
    forms -= {"over", "up", "down", "from", "with", "through", "off", "hand", "hands",
              "handed", "handing"}
    for item in items:
        text = item["prompt"].lower()
        words = set(re.findall(r"[a-z]+", text))
        assert not words & forms, (item["prompt"], words & forms)
        assert not re.search(r"hand(s|ed|ing)? (it )?over", text)
        assert item["canonical"] and item["object"] and item["verbs"]
        assert "left hand" not in item["prompt"].lower()
        assert "right hand" not in item["prompt"].lower()


# ------------------------------------------------------------------- vocab
def test_sentencepiece_vocab_round_trip(tmp_path):
    layout = TokenLayout(64, 32)
    vocab = build_vocab(["Lift the mug with right hand.", "Place the box with left hand."]
                        * 20, layout, 120)
    ids = vocab.encode_text("Lift the BOX with left hand.")
    assert all(vocab.is_text(i) for i in ids)
    assert vocab.decode_text(ids) == "lift the box with left hand."
    vocab.save(str(tmp_path))
    again = HOIVocab.load(str(tmp_path))
    assert again.size == vocab.size == vocab.text_size + layout.size + 16
    assert again.layout.hoi_start == vocab.text_size + 96
    assert again.encode_text("place the mug") == vocab.encode_text("place the mug")


# ----------------------------------------------------------------- grammar
def _vocab():
    return build_vocab(["lift the mug with right hand"] * 10, TokenLayout(20, 10), 60)


def test_random_logits_can_only_yield_decodable_hoi(rng):
    vocab = _vocab()
    for trial in range(200):
        lo = int(rng.integers(1, 6))
        hi = lo + int(rng.integers(0, 6))
        objects = rng.integers(0, 10, hi) if trial % 4 == 0 else None
        grammar = Grammar(vocab, "hoi", lo, hi, object_codes=objects)
        out = []
        while not grammar.is_complete(out):
            out.append(sample_next(rng.normal(size=vocab.size) * 5, grammar.mask(out), rng,
                                   float(rng.uniform(0.5, 2.0)), int(rng.integers(0, 5))))
            assert len(out) <= 3 * hi + 3
        streams = vocab.layout.unflatten(hoi_span(vocab, out))
        assert lo <= len(streams["object"]) <= hi
        if objects is not None:
            assert np.array_equal(streams["object"], objects[:len(streams["object"])])
        assert out[-1] == vocab.eos and out[0] == vocab.layout.hoi_start


def test_a_hand_plan_comes_first_then_a_decodable_span(rng, tmp_path):
    vocab = _vocab()
    vocab.hand_plan = True
    assert vocab.plan_id(["left", "left"]) == vocab.plan_start
    assert vocab.plan_id(["right", "left"]) == vocab.plan_id(["both"]) == vocab.size - 1
    assert vocab.plan_of(vocab.plan_id(["right"])) == "right" and vocab.plan_of(3) is None
    with pytest.raises(InvalidInput):
        vocab.plan_id(["third"])
    for trial in range(50):
        grammar = Grammar(vocab, "hoi", 1, 4, plan=True)
        out = []
        while not grammar.is_complete(out):
            out.append(sample_next(rng.normal(size=vocab.size) * 5, grammar.mask(out), rng,
                                   1.0, 0))
            assert len(out) <= 3 * 4 + 4
        assert vocab.plan_of(out[0]) in ("left", "right", "both")
        assert out[1] == vocab.layout.hoi_start and out[-1] == vocab.eos
        assert 1 <= len(vocab.layout.unflatten(hoi_span(vocab, out))["object"]) <= 4
    vocab.save(str(tmp_path))
    again = HOIVocab.load(str(tmp_path))
    assert again.hand_plan and again.size == vocab.size
    with pytest.raises(InvalidInput):
        Grammar(_vocab(), "hoi", 1, 4, plan=True)  # no plan tokens in this vocabulary


def test_hand_plan_fine_tuning_adds_the_tokens_and_generates(tiny_lm, token_corpus, tmp_path):
    from hoigpt_ros.core import objects
    from hoigpt_ros.models.lm.runtime import Sampling
    doc = load_lm_config(TINY)
    doc["train"].update(hand_plan=True)
    doc["stages"] = [dict(doc["stages"][1], tasks={"t2hoi": 1.0})]
    out = str(tmp_path / "plan")
    train_lm(doc, out, token_corpus, progress=False, init_from=tiny_lm)
    rt = _runtime(out, "torch")
    assert rt.vocab.hand_plan and rt.vocab.size == _runtime(tiny_lm, "torch").vocab.size + 3
    # the added rows start at the scale of the trained ones (not at their mean)
    from hoigpt_ros.models.lm.checkpoint import load_lm_dir
    rows = load_lm_dir(out)[0].t5.get_input_embeddings().weight.detach()
    norms = rows.norm(dim=1)
    assert norms[-3:].min() > 0.5 * norms[:-3].median()
    seq = rt.generate("Raise the mug with your left hand.", objects.get_object("mug"), 2.0,
                      sampling=Sampling(seed=1))[0]
    assert seq.num_frames == 60 and seq.meta["hand_plan"] in ("left", "right", "both")
    rng = np.random.default_rng(0)
    maker = ExampleMaker(rt.vocab)
    tokens = load_token_corpus(token_corpus, "train")[0]
    example = maker.make("t2hoi", tokens[0], 24, rng)
    hands = {g["hands"] for g in tokens[0].segments}
    assert rt.vocab.plan_of(example.target[0]) is not None
    assert example.target[1] == rt.vocab.layout.hoi_start
    if len(hands) == 1 and hands <= {"left", "right"} and len(tokens[0].codes) <= 24:
        assert rt.vocab.plan_of(example.target[0]) in (hands.pop(), "both")


def test_random_logits_text_mode_yields_text_only(rng):
    vocab = _vocab()
    for _ in range(50):
        grammar = Grammar(vocab, "text", max_text=12)
        out = []
        while not grammar.is_complete(out):
            out.append(sample_next(rng.normal(size=vocab.size) * 5, grammar.mask(out), rng,
                                   1.0))
        assert len(out) <= 13 and all(vocab.is_text(t) for t in out)


def test_grammar_rejects_bad_bounds():
    with pytest.raises(InvalidInput):
        Grammar(_vocab(), "hoi", 3, 2)
    with pytest.raises(InvalidInput):
        Grammar(_vocab(), "hoi", 1, 4, object_codes=[1, 2])


# ---------------------------------------------------------------- examples
def test_examples_of_every_task_have_the_paper_layout(token_corpus, rng):
    seqs, header = load_token_corpus(token_corpus, "train")
    vocab = build_vocab([c for s in seqs for c in s.captions], TokenLayout(
        header["hand_codes"], header["object_codes"]), 200)
    maker, lay = ExampleMaker(vocab), vocab.layout
    for task in ("t2hoi", "hoi2t", "predict", "interpolate", "hands", "span"):
        ex = maker.make(task, seqs[0], 24, rng)
        assert ex.target[-1] == vocab.eos
        if task == "interpolate":
            masked = ex.hoi.count(lay.mask)
            assert masked == len(ex.target) - 3  # <HOI> 3m ids </HOI> </s>
        if task == "hands":
            body = ex.hoi[1:-1]
            assert all(t == lay.mask for k, t in enumerate(body) if k % 3 != 2)
            assert ex.target[1:-2][2::3] == body[2::3]


# -------------------------------------------------------- training, export
def test_training_resumes_exactly(token_corpus, tmp_path):
    import torch
    from safetensors.torch import load_file
    doc = load_lm_config(TINY)
    doc["model"]["dropout"] = 0.0
    train_lm(doc, str(tmp_path / "a"), token_corpus, progress=False)
    short = dict(doc, stages=[dict(doc["stages"][0])])
    train_lm(short, str(tmp_path / "b"), token_corpus, progress=False)
    train_lm(doc, str(tmp_path / "b"), token_corpus, resume=True, progress=False)
    a, b = (load_file(str(tmp_path / r / "model.safetensors")) for r in ("a", "b"))
    assert all(torch.allclose(a[k], b[k], atol=1e-6) for k in a)


def test_caption_aids_train_resume_and_fine_tune(token_corpus, tmp_path):
    """Word dropout + the content head: resumable, and --init-from starts from weights."""
    import torch
    from safetensors.torch import load_file
    doc = load_lm_config(TINY)
    doc["model"]["dropout"] = 0.0
    doc["train"].update(decoder_word_dropout=0.3, content_loss_weight=1.0)
    doc["stages"] = [dict(s, tasks={"hoi2t": 1.0, "t2hoi": 1.0}) for s in doc["stages"]]
    train_lm(doc, str(tmp_path / "a"), token_corpus, progress=False)
    short = dict(doc, stages=[dict(doc["stages"][0])])
    train_lm(short, str(tmp_path / "b"), token_corpus, progress=False)
    assert "content" in torch.load(str(tmp_path / "b" / "train_state.pt"), weights_only=True)
    train_lm(doc, str(tmp_path / "b"), token_corpus, resume=True, progress=False)
    a, b = (load_file(str(tmp_path / r / "model.safetensors")) for r in ("a", "b"))
    assert all(torch.allclose(a[k], b[k], atol=1e-6) for k in a)
    logged = [json.loads(line) for line in open(tmp_path / "a" / "metrics.jsonl")]
    assert any("content_loss" in r for r in logged)
    # fine-tuning: a new schedule from a's weights (another model section is ignored)
    tuned = dict(short, model=dict(doc["model"], d_model=64))
    train_lm(tuned, str(tmp_path / "c"), token_corpus, progress=False,
             init_from=str(tmp_path / "a"))
    c = load_file(str(tmp_path / "c" / "model.safetensors"))
    assert c.keys() == a.keys() and any(not torch.equal(a[k], c[k]) for k in a)
    meta = yaml.safe_load(open(tmp_path / "c" / "config.yaml"))
    assert meta["model"]["d_model"] == 32 and meta["meta"]["init_from"] == str(tmp_path / "a")


def test_word_dropout_drops_only_text_ids(rng):
    import torch
    from hoigpt_ros.models.lm.content import content_targets, word_dropout
    from hoigpt_ros.models.lm.data import Example
    vocab = _vocab()
    text = vocab.encode_text("the person lifts the mug")
    hoi = [vocab.layout.hoi_start, vocab.text_size + 5, vocab.layout.hoi_end]
    labels = torch.tensor([text + [vocab.eos], hoi + [vocab.eos] + [-100] * (len(text) - 3)])
    inputs = word_dropout(labels, vocab, 0.999, rng)
    assert inputs[0, 0] == vocab.pad and inputs[1, 0] == vocab.pad  # decoder start
    assert (inputs[0, 1:] == 2).all()  # every text id of row 0 became <unk>
    assert inputs[1, 1:4].tolist() == hoi  # HOI ids are kept
    assert torch.equal(word_dropout(labels, vocab, 0.0, rng)[:, 1:],
                       torch.where(labels < 0, vocab.pad, labels)[:, :-1])
    ex = [Example("hoi2t", (), [], [], (("lift", "left"), ("pour", "both")), "mug_02"),
          Example("t2hoi", (), [], [])]
    rows, verbs, obj, hands = content_targets(ex, ["cup", "mug"])
    assert rows.tolist() == [0] and obj.tolist() == [1] and hands.tolist() == [[1.0, 1.0]]
    assert verbs.sum() == 2


def test_onnx_greedy_output_is_identical_to_torch_generate(tiny_lm):
    from hoigpt_ros.models.lm.runtime import Sampling
    onnx_rt, torch_rt = _runtime(tiny_lm, "onnx"), _runtime(tiny_lm, "torch")
    assert (onnx_rt.backend, torch_rt.backend) == ("onnxruntime", "torch")
    for text, steps in (("Lift the mug with right hand.", None), ("grab it gently", 20),
                        ("Open the laptop with both hands, then close it.", 7)):
        a = onnx_rt.text_to_codes(text, steps, 1, Sampling(0.0))[0]
        b = torch_rt.text_to_codes(text, steps, 1, Sampling(0.0))[0]
        assert np.array_equal(a, b)
        if steps:
            assert len(a) == steps
        assert onnx_rt.codes_to_text(a) == torch_rt.codes_to_text(a)


def test_guided_greedy_output_is_identical_to_torch_and_differs_from_unguided(tiny_lm):
    """Classifier-free guidance: the same ids on both backends; windows continue guided."""
    from hoigpt_ros.models.lm.runtime import Sampling
    onnx_rt, torch_rt = _runtime(tiny_lm, "onnx"), _runtime(tiny_lm, "torch")
    changed = 0
    for text, steps in (("Lift the mug with right hand.", 12), ("grab it gently", None),
                        ("Open the laptop with both hands, then close it.", 40)):
        guided = [rt.text_to_codes(text, steps, 1, Sampling(0.0, guidance=4.0))[0]
                  for rt in (onnx_rt, torch_rt)]
        assert np.array_equal(*guided)
        plain = onnx_rt.text_to_codes(text, steps, 1, Sampling(0.0, guidance=1.0))[0]
        changed += not np.array_equal(guided[0], plain)
        if steps:
            assert len(guided[0]) == steps  # 40 > the tiny model's window: continued
    assert changed >= 1  # a scale of 4 changes what greedy decoding picks
    # sampled, several rows at once: each row's guidance pairs with its own unconditional row
    rows = onnx_rt.text_to_codes("grab it gently", 10, 3, Sampling(1.0, top_k=20, top_p=0.9,
                                                                   seed=2, guidance=3.0))
    assert [len(r) for r in rows] == [10, 10, 10]
    sampled = torch_rt.text_to_codes("grab it gently", 10, 2,
                                     Sampling(1.0, top_k=20, top_p=0.9, seed=2, guidance=3.0))
    assert [len(r) for r in sampled] == [10, 10]


def test_guidance_comes_from_the_model_config_unless_the_request_sets_it(tiny_lm, tmp_path):
    import shutil
    from hoigpt_ros.models.lm.runtime import DecodingConfig, Sampling
    assert _runtime(tiny_lm, "onnx").guidance_of(Sampling()) == 1.0  # no decoding section
    copy = str(tmp_path / "language_model")
    shutil.copytree(tiny_lm, copy)
    doc = yaml.safe_load(open(os.path.join(copy, "config.yaml")))
    doc["decoding"] = {"guidance_scale": 2.5}
    yaml.safe_dump(doc, open(os.path.join(copy, "config.yaml"), "w"))
    rt = _runtime(copy, "onnx")
    assert rt.guidance_of(Sampling()) == 2.5 and rt.guidance_of(Sampling(guidance=1.0)) == 1.0
    for bad in ({"guidance_scale": float("nan")}, {"guidance_scale": 11},
                {"guidance_scale": "high"}, {"scale": 2}, {"min_seconds": -1},
                {"min_seconds": float("inf")}, {"min_seconds": 60}, {"min_seconds": True}):
        with pytest.raises(InvalidInput) as err:
            DecodingConfig.from_dict(bad)
        assert err.value.field.startswith("decoding")
    for bad in (float("inf"), -1.0, 10.5):
        with pytest.raises(InvalidInput) as err:
            Sampling(guidance=bad).check()
        assert err.value.field == "guidance"


def test_without_a_duration_no_sample_ends_before_the_models_min_seconds(tiny_lm, tmp_path,
                                                                         monkeypatch):
    import shutil
    from hoigpt_ros.core import objects
    from hoigpt_ros.models.lm import runtime
    bounds = []  # (min_steps, max_steps) of every grammar built
    grammar = runtime.Grammar
    monkeypatch.setattr(runtime, "Grammar",
                        lambda *a, **k: bounds.append(a[2:4]) or grammar(*a, **k))
    mug, text = objects.get_object("mug"), "Raise the mug."
    rt = _runtime(tiny_lm, "onnx")
    window = rt.cfg.max_steps
    rt.generate(text, mug, None, 2, runtime.Sampling(seed=1))
    assert bounds == [(1, window)] * 2  # no decoding section: the model may end anywhere
    copy = str(tmp_path / "language_model")
    shutil.copytree(tiny_lm, copy)
    doc = yaml.safe_load(open(os.path.join(copy, "config.yaml")))
    doc["decoding"] = {"min_seconds": 2.0}
    yaml.safe_dump(doc, open(os.path.join(copy, "config.yaml"), "w"))
    rt, bounds[:] = _runtime(copy, "onnx"), []
    floored = rt.generate(text, mug, None, 2, runtime.Sampling(seed=1))
    assert bounds == [(min(15, window), window)] * 2  # 2 s = 15 steps of 4 frames
    assert min(s.num_frames for s in floored) >= 4 * min(15, window)
    assert all(s.meta["duration_source"] == "model" for s in floored)
    bounds[:] = []
    assert rt.generate(text, mug, 1.0, 1, runtime.Sampling(seed=1))[0].num_frames == 30
    assert bounds == [(8, 8)]  # a stated duration is not floored (1 s: 8 steps, cut to 30)


def test_prompt_dropout_trains_on_the_unconditional_prompt(token_corpus, tmp_path):
    """Dropped captions become prompts.unconditional; 0 leaves the example stream alone."""
    from hoigpt_ros.models.lm.prompts import unconditional
    seqs, header = load_token_corpus(token_corpus, "train")
    vocab = build_vocab([c for s in seqs for c in s.captions], TokenLayout(
        header["hand_codes"], header["object_codes"]), 200)
    plain = [ExampleMaker(vocab).make("t2hoi", seqs[0], 24, np.random.default_rng(5)).text
             for _ in range(3)]
    again = [ExampleMaker(vocab, prompt_dropout=0.0).make(
        "t2hoi", seqs[0], 24, np.random.default_rng(5)).text for _ in range(3)]
    assert plain == again
    maker, rng = ExampleMaker(vocab, prompt_dropout=0.5), np.random.default_rng(0)
    texts = [maker.make("t2hoi", seqs[0], 24, rng).text for _ in range(200)]
    # the unconditional prompt, alone or with a duration phrase ("It takes 6 seconds.")
    dropped = [t for t in texts if t[0] == unconditional()[0]
               and all(re.search(r"\d s(econds)?\b", p) for p in t[1:])]
    assert 70 <= len(dropped) <= 130
    doc = load_lm_config(TINY)
    doc["train"]["prompt_dropout"] = 0.2
    doc["decoding"] = {"guidance_scale": 2.0}
    doc["stages"] = [dict(doc["stages"][0], steps=2)]
    train_lm(doc, str(tmp_path / "cfg"), token_corpus, progress=False)
    saved = yaml.safe_load(open(tmp_path / "cfg" / "config.yaml"))
    assert saved["decoding"] == {"guidance_scale": 2.0}
    with pytest.raises(InvalidInput) as err:
        train_lm(dict(doc, train=dict(doc["train"], prompt_dropout=1.0)), str(tmp_path / "x"),
                 token_corpus, progress=False)
    assert err.value.field == "train.prompt_dropout"
    for share in ("some", 1.5):
        with pytest.raises(InvalidInput) as err:
            train_lm(dict(doc, stages=[dict(doc["stages"][0], prompt_dropout=share)]),
                     str(tmp_path / "y"), token_corpus, progress=False)
        assert err.value.field == "stages[0].prompt_dropout"
    with pytest.raises(InvalidInput) as err:
        train_lm(dict(doc, decoding={"guidance_scale": -2}), str(tmp_path / "z"),
                 token_corpus, progress=False)
    assert err.value.field == "decoding.guidance_scale"


def test_runtime_generates_captions_and_completes(tiny_lm):
    from hoigpt_ros.core import objects
    rt = _runtime(tiny_lm, "onnx")
    seqs = rt.generate("Raise the mug with your right hand.", objects.get_object("mug"),
                       duration=2.0, num_samples=2)
    assert [s.num_frames for s in seqs] == [60, 60]
    assert isinstance(rt.caption(seqs[0]), str)
    given = seqs[0].features()
    for mode in ("predict", "interpolate", "hands"):
        done = rt.complete(seqs[0], mode, obj=objects.get_object("mug"))
        assert done.num_frames == 60 and done.meta["completion"] == mode
        known = rt.known_frames(60, mode)  # what it was given, it keeps exactly
        np.testing.assert_allclose(done.features()[known], given[known], atol=1e-6)
        assert np.array_equal(done.contact[known], seqs[0].contact[known])
        if mode == "hands":  # the object's motion is the given one, every frame
            np.testing.assert_allclose(done.object, seqs[0].object, atol=1e-6)
    from hoigpt_ros.models.lm.runtime import Sampling
    codes = rt.sequence_codes(seqs[0])  # 15 steps: the given tokens are kept as they are
    pred = rt.complete_codes(codes, "predict", Sampling(seed=1))
    assert pred.shape == codes.shape and np.array_equal(pred[:3], codes[:3])
    mid = rt.complete_codes(codes, "interpolate", Sampling(seed=1))
    assert np.array_equal(mid[:4], codes[:4]) and np.array_equal(mid[-4:], codes[-4:])
    hands = rt.complete_codes(codes, "hands", Sampling(seed=1))
    assert np.array_equal(hands[:, 2], codes[:, 2])


def test_a_duration_in_the_prompt_sets_the_length_unless_one_is_given(tiny_lm):
    from hoigpt_ros.core import objects
    rt = _runtime(tiny_lm, "onnx")
    mug = objects.get_object("mug")
    stated = rt.generate("Raise the mug with your right hand, for 2 seconds.", mug)[0]
    assert stated.num_frames == 60 and stated.meta["duration_source"] == "text"
    given = rt.generate("Raise the mug with your right hand, for 2 seconds.", mug, 1.0)[0]
    assert given.num_frames == 30 and given.meta["duration_source"] == "request"
    with pytest.raises(InvalidInput) as err:
        rt.generate("Raise the mug for 5 minutes.", mug)
    assert err.value.field == "text" and "300 s" in str(err.value)


def test_candidates_keep_the_samples_the_gate_is_likeliest_to_pass(tiny_lm):
    from hoigpt_ros.core import objects
    from hoigpt_ros.models.attach import unheld_seconds, unreachable_seconds
    from hoigpt_ros.models.lm.runtime import UNHELD_SLACK_S, Sampling
    rt = _runtime(tiny_lm, "onnx")
    mug, text = objects.get_object("mug"), "Raise the mug with your right hand."
    sampling = Sampling(seed=3)
    # the candidates are the samples of one batch of that size with the same seed
    drawn = rt.text_to_codes(text, rt.steps_for(2.0), 4, sampling)
    done = [rt.decode(c, mug, 60) for c in drawn]
    plain = [rt.decode(c, mug, 60, refine=False, attach=False) for c in drawn]
    keys = [(unheld_seconds(d, rt.attach_config) > UNHELD_SLACK_S,
             unreachable_seconds(p, mug, rt.attach_config), k)
            for k, (p, d) in enumerate(zip(plain, done))]
    assert len({key[:2] for key in keys}) > 1  # the candidates differ in what is ranked
    kept = rt.generate(text, mug, 2.0, 2, sampling, candidates=2)
    order = [k[2] for k in sorted(keys)][:2]
    assert [s.meta["candidate"] for s in kept] == order
    assert [s.meta["unreachable_s"] for s in kept] == [keys[k][1] for k in order]
    best = rt.generate(text, mug, 2.0, 1, sampling, candidates=4)[0]
    assert (best.meta["unheld_s"] > UNHELD_SLACK_S, best.meta["unreachable_s"]) \
        == min(keys)[:2]
    np.testing.assert_array_equal(best.object, done[min(keys)[2]].object)
    with pytest.raises(InvalidInput) as err:
        rt.generate(text, mug, 2.0, 16, sampling, candidates=16)  # 256 drawn
    assert err.value.field == "candidates"


def _deepest(seq, obj, side="right"):
    """Deepest (m) the hand's surface samples reach into ``obj`` over the sequence."""
    from hoigpt_ros.core import geometry, hand
    k = ("left", "right").index(side)
    fk = hand.hand_fk_from_feature(np.asarray(seq.hand(side), np.float64), side,
                                   float(seq.hand_scale[k]))
    points = hand.hand_surface(fk, side)[0]
    sd = geometry.signed_distance_world(obj, points, np.asarray(seq.object, np.float64))[0]
    return float(-np.min(sd))


def test_settling_pushes_an_attached_hand_out_and_labels_it_again(tiny_lm):
    from hoigpt_ros.core import objects
    from hoigpt_ros.data import procedural
    from hoigpt_ros.models.attach import label_contacts
    rt = _runtime(tiny_lm, "onnx")
    seq = procedural.generate_sequence(9)  # a can lifted and put down by the right hand
    obj = objects.object_from_spec(seq.meta["object_spec"])
    seq.object_points, seq.object_normals = obj.sample_surface(1024, seed=0)
    inside = seq.copy()
    towards = np.asarray(inside.object[:, :2], np.float64) - inside.right[:, :2]
    towards /= np.linalg.norm(towards, axis=1, keepdims=True)
    inside.right[:, :2] += 0.025 * towards  # the hand pressed 2.5 cm towards the axis
    settled = rt.settled(inside, obj)
    assert _deepest(inside, obj) > 0.012
    assert _deepest(settled, obj) < 0.5 * _deepest(inside, obj)
    np.testing.assert_array_equal(settled.contact, label_contacts(settled, obj))
    assert settled.contact[:, 1].mean() >= 0.9 * seq.contact[:, 1].mean()
    np.testing.assert_array_equal(settled.object, inside.object)  # only hands move
    assert rt.settled(inside, obj, refine=False) is inside


def _model_copy(tiny_lm, tmp_path):
    import shutil
    model = str(tmp_path / "language_model")
    shutil.copytree(tiny_lm, model)
    return model


def _held_and_idle(rt, codes, obj, hands="both"):
    """(finished candidate, held, idle hands) per candidate, as the ranking computes them."""
    from hoigpt_ros.core.sequence import acting_sides
    from hoigpt_ros.models.attach import unheld_seconds
    from hoigpt_ros.models.lm.runtime import ACTING_MIN_S, UNHELD_SLACK_S, idle_hands
    out = []
    for c in codes:
        done = rt.finished(rt._plain_decode(c, obj, 60), obj, hands=hands, settle=False)
        out.append((done, unheld_seconds(done, rt.attach_config) <= UNHELD_SLACK_S,
                    idle_hands(done, acting_sides(hands), ACTING_MIN_S)))
    return out


def test_a_hand_plan_keeps_the_other_hand_on_resting_codes(tiny_lm, token_corpus, tmp_path):
    from hoigpt_ros.core import objects
    from hoigpt_ros.models.lm.hand_plan import HandPlanReader, train_hand_plan
    from hoigpt_ros.models.lm.runtime import Sampling
    model = _model_copy(tiny_lm, tmp_path)
    summary = train_hand_plan(token_corpus, model, progress=False)
    assert summary["train_captions"] > 0 and summary["resting_codes"] > 0
    rt = _runtime(model, "onnx")
    reader = rt.hand_reader
    assert isinstance(reader, HandPlanReader)
    mug, text = objects.get_object("mug"), "Raise the mug with your right hand."
    seq = rt.generate(text, mug, 2.0, 1, Sampling(seed=2), hand_plan="right")[0]
    assert seq.meta["hand_plan"] == "right" and seq.meta["hand_plan_source"] == "request"
    left = rt.text_to_codes(text, rt.steps_for(2.0), 3, Sampling(seed=2), hand_plan="right")
    assert all(reader.resting[c[:, 0]].all() for c in left)
    assert rt.read_hand_plan(text) == ("right", "words", 1.0)
    # with a stated plan, held candidates in which a planned hand does not act rank later
    drawn = rt.text_to_codes(text, rt.steps_for(2.0), 6, Sampling(seed=4), hand_plan="both")
    keys = [(not held, held and idle > 0, idle)
            for _, held, idle in _held_and_idle(rt, drawn, mug)]
    (index, ranking, _), = rt._ranked_candidates(drawn, mug, 60, 1, "both")
    assert len({k[:2] for k in keys}) > 1 and keys[index][:2] == min(k[:2] for k in keys)
    assert ranking["idle_hands"] == keys[index][2]
    both = rt.generate("Raise the mug with both hands.", mug, 2.0, 1, Sampling(seed=2),
                       candidates=4)[0]
    assert both.meta["hand_plan"] == "both" and both.meta["hand_plan_source"] == "words"
    assert both.meta["idle_hands"] in (0, 1, 2)
    plan, source, p = rt.read_hand_plan("Raise the mug a little.")  # no side: the reader
    assert source in ("reader", "model") and 0 < p <= 1 and (plan is None) == (source == "model")
    with pytest.raises(InvalidInput) as err:
        rt.generate(text, mug, 2.0, 1, hand_plan="third")
    assert err.value.field == "hand_plan"


def test_candidates_that_show_the_prompts_verbs_come_first(tiny_lm, token_corpus, tmp_path):
    from hoigpt_ros.core import objects
    from hoigpt_ros.models.lm.runtime import Sampling
    from hoigpt_ros.models.lm.verb_plan import VERB_CHECKS, train_verb_plan
    model = _model_copy(tiny_lm, tmp_path)
    summary = train_verb_plan(token_corpus, model, progress=False)
    assert summary["clauses"] > 0 and summary["val_accuracy"] > 0.9
    rt = _runtime(model, "onnx")
    mug, text = objects.get_object("mug"), "Lift the mug with both hands, then rotate it."
    drawn = rt.text_to_codes(text, rt.steps_for(2.0), 6, Sampling(seed=4), hand_plan="both")
    keys = [(sum(not VERB_CHECKS[v](done) for v in ("lift", "rotate")), not held,
             held and idle > 0) for done, held, idle in _held_and_idle(rt, drawn, mug)]
    (index, ranking, _), = rt._ranked_candidates(drawn, mug, 60, 1, "both", ["lift", "rotate"])
    assert len(set(keys)) > 1 and keys[index] == min(keys)
    assert ranking["verbs_missed"] == keys[index][0]
    trained = load_token_corpus(token_corpus, "train")[0][0]  # a caption it was fitted on
    caption, verbs = trained.captions[0], [g["verb"] for g in trained.segments]
    seq = rt.generate(caption.replace(trained.object_id, "mug"), mug, 2.0, 1,
                      Sampling(seed=2), candidates=4)[0]
    assert seq.meta["verb_plan"] == verbs
    assert 0 <= seq.meta["verbs_missed"] <= len(verbs)


@pytest.mark.parametrize("kwargs, field", [
    (dict(text=""), "text"), (dict(text="x" * 5000), "text"), (dict(text=5), "text"),
    (dict(duration=float("nan")), "duration"), (dict(duration=-1), "duration"),
    (dict(duration=1e9), "duration"), (dict(num_samples=0), "num_samples"),
    (dict(num_samples=2.5), "num_samples")])
def test_bad_requests_name_the_field(tiny_lm, kwargs, field):
    from hoigpt_ros.core import objects
    rt = _runtime(tiny_lm, "onnx")
    args = dict(text="Lift the mug.", duration=2.0, num_samples=1)
    args.update(kwargs)
    with pytest.raises(InvalidInput) as err:
        rt.generate(args["text"], objects.get_object("mug"), args["duration"],
                    args["num_samples"])
    assert err.value.field == field


def test_local_flan_t5_directory_is_loaded_and_resized(token_corpus, tmp_path):
    """A tiny T5 + SentencePiece tokenizer written in the Hugging Face layout."""
    from transformers import T5Config, T5ForConditionalGeneration, T5Tokenizer
    from hoigpt_ros.models.lm.checkpoint import load_lm_dir
    from hoigpt_ros.models.lm.vocab import train_sentencepiece
    base = tmp_path / "flan"
    base.mkdir()
    proc = train_sentencepiece(["lift the mug with right hand", "place the box"] * 30, 80)
    pieces = [(proc.id_to_piece(i), proc.get_score(i)) for i in range(proc.get_piece_size())]
    T5Tokenizer(vocab=pieces, extra_ids=0).save_pretrained(str(base))
    T5ForConditionalGeneration(T5Config(
        vocab_size=proc.get_piece_size(), d_model=16, d_ff=32, d_kv=8, num_heads=2,
        num_layers=1, decoder_start_token_id=0)).save_pretrained(str(base))
    doc = load_lm_config(TINY)
    doc["model"] = dict(doc["model"], pretrained=str(base))
    out = tmp_path / "run"
    train_lm(doc, str(out), token_corpus, progress=False)
    model, vocab, _ = load_lm_dir(str(out))
    assert vocab.kind == "hf" and vocab.text_size >= proc.get_piece_size()
    assert model.t5.get_input_embeddings().weight.shape[0] == vocab.size
    assert model.t5.config.d_model == 16
    rt = _runtime(str(out), "torch")
    from hoigpt_ros.models.lm.runtime import Sampling
    assert rt.text_to_codes("lift the mug", 3, 1, Sampling(0.0))[0].shape == (3, 3)


# ------------------------------------------------------------------ probes
def test_motion_content_judges_corpus_motion_and_catches_a_frozen_object():
    from hoigpt_ros.data.procedural import generate_sequence
    from hoigpt_ros.models.evaluate import object_model
    from hoigpt_ros.models.lm.probe import motion_content
    moving = {"move", "lift", "place", "hand over", "rotate"}
    judged = 0
    for i in range(2, 30):
        seq = generate_sequence(i)
        segs = seq.meta["segments"]
        verbs, hands = [s["verb"] for s in segs], [s["hands"] for s in segs]
        if not moving & set(verbs):
            continue
        obj = object_model(seq)
        assert motion_content(seq, obj, verbs, hands)["passed"], (i, verbs)
        frozen = seq.copy()
        frozen.object[:] = seq.object[:1]
        assert not motion_content(frozen, obj, verbs, hands)["passed"], (i, verbs)
        judged += 1
        if judged == 4:
            break
    assert judged == 4


def test_lm_prompts_reports_whether_the_captioner_reads_its_input(tiny_lm, token_corpus):
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "hoigpt_ros", "eval", "lm-prompts", "--models",
                          tiny_lm, "--tokens", token_corpus, "--split", "train",
                          "--match-split", "train", "--limit", "3"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    line = next(ln for ln in out.stdout.splitlines() if "hoi2t caption NLL" in ln)
    figures = [float(x.split()[0]) for x in line.split("caption ")[2:]]
    assert len(figures) == 2 and all(f > 0 for f in figures), line


def test_with_a_clause_reader_the_caption_names_what_it_reads(tiny_lm, token_corpus, tmp_path):
    import shutil

    from hoigpt_ros.core import objects
    from hoigpt_ros.data.procedural.motion import VERBS
    from hoigpt_ros.models.lm.clause_reader import (ReaderTrainConfig, template_of,
                                                    train_clause_reader)
    from hoigpt_ros.models.lm.step_motion import FRAME_FEATURES, step_motion
    plain = _runtime(tiny_lm, "onnx")
    seq = plain.generate("Lift the mug with right hand.", objects.get_object("mug"),
                         duration=3.0)[0]
    codes = plain.sequence_codes(seq)
    assert plain.clause_reader is None
    assert plain.caption(seq) == plain.codes_to_text(codes)  # no reader: the T5's words
    lm = str(tmp_path / "language_model")
    shutil.copytree(tiny_lm, lm)
    train_clause_reader(token_corpus, lm, ReaderTrainConfig(embed=8, width=16, epochs=2),
                        progress=False)
    rt = _runtime(lm, "onnx")
    assert rt.clause_reader is not None
    reader = rt.clause_reader
    # pin what it reads (a 2-epoch reader reads anything): "lift" with the right hand
    verb_w, verb_b = reader.verb_head
    verb_b = np.full_like(verb_b, -10.0)
    verb_b[VERBS.index("lift")] = 10.0
    reader.verb_head = (np.zeros_like(verb_w), verb_b)
    reader.hand_head = (np.zeros_like(reader.hand_head[0]), np.array([-5.0, 5.0, -5.0]))
    motion = step_motion(seq.features(), seq.fps, len(codes))
    assert reader.motion_width == motion.shape[1] == 4 * FRAME_FEATURES  # 4 frames a step
    with pytest.raises(InvalidInput) as err:
        reader.read(codes)  # it reads the motion too
    assert err.value.field == "motion"
    assert reader.read(codes, motion) == [("lift", "right")]
    written = template_of(rt.codes_to_text(codes))([("lift", "right")], "mug")
    assert rt.caption(seq) == written and ("lifts" in written or "Lift" in written)
    verb_b = np.full_like(verb_b, -10.0)
    verb_b[-1] = 10.0  # the last class: no action
    reader.verb_head = (np.zeros_like(verb_w), verb_b)
    assert reader.read(codes, motion) == [] and rt.caption(seq) == rt.codes_to_text(codes)


def test_the_paraphrase_judge_captions_what_it_generated(tiny_lm):
    from hoigpt_ros.models.lm.probe import paraphrase_content
    rt = _runtime(tiny_lm, "onnx")
    item = dict(prompt="Give the mug a lift using your right hand.", object="mug",
                verbs=["lift"], hands=["right"])
    res = paraphrase_content(rt, [item, dict(item, hands=["left"])], progress=False)
    assert res["count"] == 2 and 0.0 <= res["captions_rate"] <= 1.0
    from hoigpt_ros.models.eval_baselines import clauses_named
    for row, hands in zip(res["rows"], ("right", "left")):
        assert isinstance(row["caption"], str) and row["caption"]
        named = "mug" in row["caption"] and "lift" in row["caption"].lower() \
            and f"{hands} hand" in row["caption"]
        assert row["caption_named"] is named \
            is clauses_named(row["caption"], [("lift", hands)], "mug")
