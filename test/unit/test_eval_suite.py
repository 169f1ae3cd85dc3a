"""The evaluation suite: metrics on constructed cases, baselines, the harness, the CLI."""

import json
import os

import numpy as np
import pytest

from hoigpt_ros.cli import main
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.data.captions import describe, object_display_name
from hoigpt_ros.models import metrics
from hoigpt_ros.models.eval_baselines import (caption_content, completion_window,
                                              constant_velocity, linear_interpolation,
                                              task_input, verb_named)
from hoigpt_ros.models.evaluate import hand_keypoints
from hoigpt_ros.models.synthetic import synthetic_sequence

pytestmark = pytest.mark.unit

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
VERBS = ("lift", "place", "shake", "rotate", "hand over", "pour")
HANDS = ("left", "right", "both")


# ------------------------------------------------------------ constructed cases
def test_identical_sets_give_fid_zero_and_a_shift_gives_its_squared_length(rng):
    a = rng.normal(size=(400, 16))
    assert metrics.frechet_distance(a, a) == pytest.approx(0.0, abs=1e-6)
    shift = np.zeros(16)
    shift[3] = 0.5
    assert metrics.frechet_distance(a, a + shift) == pytest.approx(0.25, abs=1e-6)


def test_shuffled_pairing_drops_r_precision_to_chance(rng):
    text = rng.normal(size=(32 * 250, 8))
    motion = text + 0.01 * rng.normal(size=text.shape)
    top, mm = metrics.r_precision(text, motion, rng=np.random.default_rng(0))
    assert top[0] > 0.99 and mm < 0.1
    shuffled = motion[rng.permutation(len(motion))]
    top, _ = metrics.r_precision(text, shuffled, rng=np.random.default_rng(0))
    assert top[0] == pytest.approx(1 / 32, abs=0.008)
    assert top[2] == pytest.approx(3 / 32, abs=0.012)


def test_diversity_and_multimodality_on_constructed_sets():
    basis = np.eye(40)  # every two distinct rows are sqrt(2) apart
    assert metrics.diversity(basis) == pytest.approx(np.sqrt(2))
    assert metrics.diversity(3.0 * basis) == pytest.approx(3.0 * np.sqrt(2))
    scales = np.array([1.0, 2.0, 3.0, 4.0])
    samples = scales[:, None, None] * np.eye(5)[None]  # (texts 4, samples 5, D 5)
    assert metrics.multimodality(samples, pairs=10) == pytest.approx(np.sqrt(2) * 2.5)
    same = np.repeat(np.ones((4, 1, 5)), 5, axis=1)
    assert metrics.multimodality(same) == 0.0


def test_ade_of_a_sequence_against_itself_is_zero_and_grows_exactly_with_an_offset():
    seq = synthetic_sequence(3, 24)
    kp = 100.0 * hand_keypoints(seq)
    assert metrics.ade_fde(kp, kp) == (0.0, 0.0)
    moved = seq.copy()
    d = np.array([0.03, -0.04, 0.0])  # 5 cm
    moved.left[:, :3] += d
    moved.right[:, :3] += d
    ade, fde = metrics.ade_fde(100.0 * hand_keypoints(moved), kp)
    assert ade == pytest.approx(5.0, abs=1e-4) and fde == pytest.approx(5.0, abs=1e-4)


def test_baselines_are_exact_on_linear_motion():
    seq = synthetic_sequence(4, 40)
    frames = seq.features()
    frames[:] = frames[0]
    frames[:, :3] += np.linspace(0, 0.2, 40)[:, None] * np.array([1.0, 0.0, 0.0])
    frames[:, 99:102] += np.linspace(0, 0.1, 40)[:, None]
    seq.left[:], seq.right[:], seq.object[:] = frames[:, :99], frames[:, 99:198], frames[:, 198:]
    cases = ((constant_velocity, "predict"), (linear_interpolation, "interpolate"))
    for baseline, mode in cases:
        out = baseline(seq)
        a, b = completion_window(seq.num_frames, mode)
        ade, fde = metrics.ade_fde(hand_keypoints(out)[a:b], hand_keypoints(seq)[a:b])
        assert ade < 1e-5 and fde < 1e-5
    assert completion_window(40, "predict") == (8, 40)
    assert completion_window(40, "interpolate") == (10, 30)


def test_task_inputs_hide_what_the_task_does_not_give():
    seq = synthetic_sequence(5, 40)
    seq.meta["segments"] = [dict(verb="lift", hands="left", start=0, end=40)]
    given = task_input(seq, "predict")
    assert given.captions == [] and "segments" not in given.meta
    np.testing.assert_array_equal(given.features()[8:], np.repeat(seq.features()[7:8], 32, 0))
    np.testing.assert_array_equal(given.features()[:8], seq.features()[:8])
    hands = task_input(seq, "hands")
    np.testing.assert_array_equal(hands.object, seq.object)
    assert not np.allclose(hands.left, seq.left) and not hands.contact.any()


def test_caption_content_accepts_inflections_and_needs_object_and_hands():
    seq = synthetic_sequence(0, 20)
    obj = object_display_name(seq.object_id)
    seq.meta["segments"] = [dict(verb="hand over", hands="right"),
                            dict(verb="shake", hands="both")]
    for caption in describe([("hand over", "right"), ("shake", "both")], obj):
        assert caption_content(caption, seq), caption
    assert caption_content(f"The person hands it over to the {obj} with the right hand and "
                           "shakes it with both hands.", seq)
    assert not caption_content(f"Shake the {obj} with both hands.", seq)
    assert not caption_content("Hand over the thing with right hand, then shake it with "
                               "both hands.", seq)
    assert not caption_content(f"Hand over the {obj} with left hand, then shake it with "
                               "both hands.", seq)
    assert verb_named("lift", "it was lifted") and not verb_named("lift", "it was placed")
    seq.meta["segments"] = []
    assert caption_content("anything", seq) is None


def test_mean_ci():
    assert metrics.mean_ci([2.0]) == (2.0, 0.0)
    mean, ci = metrics.mean_ci([1.0, 2.0, 3.0])
    assert mean == 2.0 and ci == pytest.approx(1.96 / np.sqrt(3))


# ------------------------------------------------------------------ the harness
def _corpus_sequences():
    """88 synthetic sequences, each with one distinct two-clause caption and segments."""
    out = []
    for i in range(88):
        seq = synthetic_sequence(i, 48)
        clauses = [(VERBS[i % 6], HANDS[(i // 6) % 3]),
                   (VERBS[(i // 18) % 6], HANDS[(i // 108) % 3])]
        seq.captions = describe(clauses, object_display_name(seq.object_id))[:1]
        seq.meta.update(id=f"t{i:03d}", split=("train", "test")[i % 2] if i < 80 else "val",
                        segments=[dict(verb=v, hands=h, start=0, end=48) for v, h in clauses])
        out.append(seq)
    return out


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    from hoigpt_ros.data.corpus_io import write_corpus
    root = tmp_path_factory.mktemp("eval")
    write_corpus(_corpus_sequences(), str(root / "corpus"))
    return str(root / "corpus")


@pytest.fixture(scope="module")
def evaluator_dir(corpus, tmp_path_factory):
    import torch
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    out = str(tmp_path_factory.mktemp("evaluator") / "tiny")
    config = os.path.join(REPO, "config", "evaluator", "tiny.yaml")
    code = main(["train", "evaluator", "--config", config, "--data", corpus, "--out", out,
                 "--no-progress"])
    torch.set_num_threads(threads)
    assert code == 0 and os.path.isfile(os.path.join(out, "model.safetensors"))
    return out


def _bag_of_words(texts):
    """A cheap stand-in sentence vector for the NN text retrieval (hashed words)."""
    out = np.zeros((len(texts), 64), np.float32)
    for i, text in enumerate(texts):
        for word in text.lower().replace(",", " ").replace(".", " ").split():
            out[i, sum(map(ord, word)) % 64] += 1.0
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)


class GroundTruthOracle:
    """A language model of the Runtime protocol that answers with the ground truth.

    Only for checking the harness' plumbing: its rows must equal the Real rows.
    """

    has_language_model = True

    def __init__(self, seqs):
        self.by_caption = {s.captions[0]: s for s in seqs}
        self.by_id = {s.meta["id"]: s for s in seqs}
        self.calls = []

    def generate(self, text, object_id, object_spec=None, duration=None, num_samples=1,
                 seed=0, temperature=1.0):
        seq = self.by_caption[text]
        assert seq.object_id == object_id and duration == pytest.approx(seq.duration)
        return [seq.copy() for _ in range(num_samples)]

    def caption(self, seq):
        assert seq.captions == []  # the task input carries no caption
        return self.by_id[seq.meta["id"]].captions[0]

    def complete(self, seq, mode, seed=0):
        gt = self.by_id[seq.meta["id"]]
        a, b = completion_window(gt.num_frames, mode)
        if mode != "hands":  # the hidden frames are not the ground truth's
            assert not np.allclose(seq.features()[a:b], gt.features()[a:b])
        self.calls.append(mode)
        return gt.copy()


def _context(corpus, evaluator_dir, lm=None):
    from hoigpt_ros.models.eval_suite import EvalContext, EvalSettings
    settings = EvalSettings(repeats=3, max_sequences=40, samples=2, plausibility_items=2,
                            frame_stride=12, seed=1)
    return EvalContext(corpus, "test", evaluator_dir, settings=settings, lm=lm,
                       progress=False, sentences=_bag_of_words)


def _metrics(result):
    return {r["method"]: {k: v["mean"] for k, v in r["metrics"].items()}
            for r in result["rows"]}


@pytest.mark.usefixtures("one_thread")
def test_harness_tables_with_a_ground_truth_oracle_equal_real(corpus, evaluator_dir):
    from hoigpt_ros.models.eval_report import format_markdown, format_text
    from hoigpt_ros.models.eval_tables import run_table
    from hoigpt_ros.data.corpus_io import CorpusReader
    oracle = GroundTruthOracle(list(CorpusReader(corpus).iter("test")))
    ctx = _context(corpus, evaluator_dir, oracle)
    assert len(ctx.items) == 32  # whole batches of 32
    t2hoi = _metrics(run_table("t2hoi", ctx))
    assert set(t2hoi) == {"Real", "NN retrieval", "HOIGPT (LM)"}
    real, lm = t2hoi["Real"], t2hoi["HOIGPT (LM)"]
    for key in ("top1", "top2", "top3", "mmdist", "diversity", "iv_cm3", "pen_mm"):
        assert lm[key] == pytest.approx(real[key], abs=1e-9), key
    assert real["fid"] < 1e-6 and lm["fid"] < 1e-6 and lm["mmodality"] == 0.0
    assert "mmodality" not in real and t2hoi["NN retrieval"]["fid"] > 0.0
    hoi2t = run_table("hoi2t", ctx)
    rows = _metrics(hoi2t)
    assert rows["HOIGPT (LM)"] == rows["Real"] and rows["Real"]["content_%"] == 100.0
    for mode in ("predict", "interpolate"):
        result = _metrics(run_table(mode, ctx))
        assert result["HOIGPT (LM)"]["ade_cm"] == 0.0 and result["HOIGPT (LM)"]["fid"] < 1e-6
        baseline = [m for m in result if m != "HOIGPT (LM)"][0]
        assert result[baseline]["ade_cm"] > 0.0
    hands = run_table("hands-from-object", ctx)
    rows = _metrics(hands)
    assert rows["HOIGPT (LM)"] == pytest.approx(rows["Real"], abs=1e-9)
    assert set(oracle.calls) == {"predict", "interpolate", "hands"}
    assert len(oracle.calls) == 32 * 2 * 3  # items x samples x modes
    for text in (format_text(hands), format_markdown(hands)):
        assert "Table 5" in text and "HOIGPT (LM)" in text and "±" in text
    assert len(hands["hashes"]["corpus_manifest"]) == 64
    assert set(hands["hashes"]["evaluator"]) == {"config.yaml", "model.safetensors",
                                                 "normalization.json", "vocab.json"}


@pytest.mark.usefixtures("one_thread")
def test_cli_round_trip_writes_json_markdown_and_png(corpus, evaluator_dir, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["eval", "hoi2t", "--data", corpus, "--evaluator", evaluator_dir,
                 "--model", str(tmp_path / "no_lm"), "--quick", "--no-progress",
                 "--json", str(out / "t.json"), "--markdown", str(out / "t.md"),
                 "--plot", str(out / "t.png")])
    assert code == 0
    printed = capsys.readouterr().out
    assert "Table 4" in printed and "no language model" in printed and "sha256" in printed
    doc = json.loads((out / "t.json").read_text())
    assert [r["method"] for r in doc["rows"]] == ["Real", "NN"]
    assert doc["settings"]["quick"] and doc["items"] == 32
    assert str(tmp_path) not in json.dumps(doc)  # no local paths in a result
    assert (out / "t.md").read_text().startswith("### Table 4")
    assert (out / "t.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_names_a_missing_corpus_or_evaluator(corpus, tmp_path, capsys):
    code = main(["eval", "predict", "--data", str(tmp_path / "nope"), "--quick"])
    assert code == 2 and "data" in capsys.readouterr().err
    code = main(["eval", "predict", "--data", corpus, "--evaluator", str(tmp_path), "--quick"])
    assert code == 2 and "evaluator" in capsys.readouterr().err
    code = main(["train", "evaluator", "--data", str(tmp_path / "nope")])
    assert code == 2 and "data" in capsys.readouterr().err


def test_settings_are_validated():
    from hoigpt_ros.models.eval_suite import EvalSettings
    with pytest.raises(InvalidInput, match="max_sequences"):
        EvalSettings(max_sequences=8).validate()
    with pytest.raises(InvalidInput, match="repeats"):
        EvalSettings(repeats=0).validate()
