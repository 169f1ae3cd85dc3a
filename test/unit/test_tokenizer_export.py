"""ONNX export of the tokenizer, the onnxruntime/torch runtime and the codec CLI."""

import json
import os
import shutil

import numpy as np
import pytest
import torch

from hoigpt_ros.core.errors import HOIError, InvalidInput
from hoigpt_ros.core.sequence import HOISequence
from hoigpt_ros.models.checkpoint import load_model_dir
from hoigpt_ros.models.export import export_model_dir
from hoigpt_ros.models.runtime import FEATURE_INPUTS, ONNX_FILES, TokenizerRuntime
from hoigpt_ros.models.synthetic import synthetic_sequence
from hoigpt_ros.models.trainer import train_tokenizer

ort = pytest.importorskip("onnxruntime")
onnx = pytest.importorskip("onnx")

# Tiny models: the shared one_thread fixture avoids OpenMP oversubscription.
pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("one_thread")]

TINY = dict(model=dict(width=32, code_dim=32, depth=2, hand_codes=64, object_codes=64,
                       joint_codes=64, pointnet_dim=32, num_points=128),
            loss=dict(geo_frames=2, geo_object_points=32, geo_hand_points=32),
            train=dict(steps=4, batch_size=4, warmup_steps=1, val_every=0, ckpt_every=0),
            data=dict(synthetic=dict(sequences=4, frames=64)))


# the second model also has decoder context blocks (model.decoder_context)
@pytest.fixture(scope="module", params=[dict(), dict(placement=True, decoder_context=1)],
                ids=["world", "placement_context"])
def exported(tmp_path_factory, request):
    torch.set_num_threads(1)
    out = str(tmp_path_factory.mktemp("exported"))
    doc = dict(TINY, model=dict(TINY["model"], **request.param))
    train_tokenizer(doc, out, progress=False)
    assert TokenizerRuntime(out).backend == "onnxruntime"  # training exports at the end
    export_model_dir(out)
    return out


@pytest.mark.parametrize("frames", [16, 100])
def test_onnx_matches_torch_within_1e4(exported, frames):
    model = load_model_dir(exported)[0]
    gen = torch.Generator().manual_seed(frames)
    feats = [torch.randn(1, frames, d, generator=gen) for d in (99, 99, 10)]
    points = torch.randn(1, 128, 6, generator=gen)
    cond = torch.randn(1, 4, generator=gen)
    graphs = {name: ort.InferenceSession(os.path.join(exported, f"{name}.onnx"))
              for name in ("shape", "encoder", "decoder")}
    extra = dict(placement=cond.numpy()) if model.config.placement else {}
    shape = graphs["shape"].run(None, dict(points=points.numpy(), **extra))[0]
    torch_shape = model.shape_feature(points, cond)
    np.testing.assert_allclose(shape, torch_shape.numpy(), atol=1e-5, rtol=0)
    inputs = dict(zip(FEATURE_INPUTS, (f.numpy() for f in feats)), shape=shape)
    onnx_ids = graphs["encoder"].run(None, inputs)
    torch_ids = model.encode_indices(*feats, points, cond)
    for key, ids in zip(model.token_keys, onnx_ids):
        np.testing.assert_array_equal(ids, torch_ids[key].numpy())
    dec_inputs = {k: torch_ids[k].numpy() for k in model.token_keys}
    onnx_out = graphs["decoder"].run(None, dict(dec_inputs, shape=shape))
    torch_out = model.decode_indices(torch_ids, points, cond)
    for a, b in zip(onnx_out, torch_out):
        assert a.shape == tuple(b.shape) == (1, frames, a.shape[-1])
        np.testing.assert_allclose(a, b.numpy(), atol=1e-4, rtol=0)


def test_onnx_opset_and_dynamic_time_axis(exported):
    graph = onnx.load(os.path.join(exported, "encoder.onnx"))
    assert max(o.version for o in graph.opset_import if o.domain in ("", "ai.onnx")) >= 17
    dims = graph.graph.input[0].type.tensor_type.shape.dim
    assert dims[1].dim_param == "frames"


def test_every_convolution_is_exported_as_2d(exported):
    for name in ONNX_FILES:  # onnxruntime's NCHWc kernels take 2-D
        graph = onnx.load(os.path.join(exported, name)).graph
        convs = [n for n in graph.node if n.op_type == "Conv"]
        kernels = [list(onnx.helper.get_attribute_value(a)) for n in convs
                   for a in n.attribute if a.name == "kernel_shape"]
        assert len(kernels) == len(convs) >= 3
        assert all(len(k) == 2 and k[0] == 1 for k in kernels), name


def test_runtime_backends_agree(exported):
    seq = synthetic_sequence(9, 45)
    rt_onnx = TokenizerRuntime(exported)
    rt_torch = TokenizerRuntime(exported, backend="torch")
    assert (rt_onnx.backend, rt_torch.backend) == ("onnxruntime", "torch")
    a, b = rt_onnx.encode(seq), rt_torch.encode(seq)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    place = [0.05, 0.3, 1.0]
    ra = rt_onnx.decode(a, seq.object_points, seq.object_normals, num_frames=45,
                        placement=place)
    rb = rt_torch.decode(a, seq.object_points, seq.object_normals, num_frames=45,
                         placement=place)
    np.testing.assert_allclose(ra.features(), rb.features(), atol=1e-4)


def test_decode_places_the_motion_where_asked(exported):
    seq = synthetic_sequence(5, 40)
    rt = TokenizerRuntime(exported)
    tokens = rt.encode(seq)
    here = rt.decode(tokens, seq.object_points, placement=[0.0, 0.3, 0.0]).features()
    there = rt.decode(tokens, seq.object_points, placement=[0.1, 0.2, np.pi / 2]).features()
    if not rt.normalizer.placement:  # world-frame model: the placement is ignored
        np.testing.assert_allclose(here, there)
    else:  # moved (a quarter turn, 10 cm): the decoded object track goes with it
        assert np.abs(there[:, 198:201] - here[:, 198:201]).max() > 0.05
    for bad in ([0.0, 0.3], [0.0, np.nan, 0.0]):
        with pytest.raises(InvalidInput) as err:
            rt.decode(tokens, seq.object_points, placement=bad)
        assert err.value.field == "placement"


def test_runtime_falls_back_to_torch_without_onnx_files(exported, tmp_path):
    bare = str(tmp_path / "bare")
    shutil.copytree(exported, bare)
    os.remove(os.path.join(bare, "shape.onnx"))  # any of the three missing
    assert TokenizerRuntime(bare).backend == "torch"
    with pytest.raises(HOIError, match="shape.onnx"):
        TokenizerRuntime(bare, backend="onnx")


def test_a_round_trip_computes_the_object_condition_once(exported):
    rt = TokenizerRuntime(exported)
    calls = []
    shape = rt._backend.shape
    rt._backend.shape = lambda *a: calls.append(1) or shape(*a)
    seq, other = synthetic_sequence(2, 40), synthetic_sequence(3, 40)
    first = rt.reconstruct(seq)
    assert len(calls) == 1
    tokens = rt.encode(seq)  # the same object: kept
    assert len(calls) == 1
    # another object is not decoded with the kept condition of the first
    moved = rt.decode(tokens, other.object_points * 1.5, other.object_normals)
    assert len(calls) == 2
    fresh = TokenizerRuntime(exported).decode(tokens, other.object_points * 1.5,
                                              other.object_normals)
    np.testing.assert_allclose(moved.features(), fresh.features(), atol=1e-6)
    assert not np.allclose(first.features(), moved.features(), atol=1e-6)
    rt.forget_object()
    rt.decode(tokens, other.object_points * 1.5, other.object_normals)
    assert len(calls) == 3


def test_tokenize_detokenize_cli_roundtrip(exported, tmp_path):
    from hoigpt_ros.cli import main
    seq = synthetic_sequence(4, 30)
    seq_path = seq.save(str(tmp_path / "seq.npz"))
    tokens_path = str(tmp_path / "tokens.json")
    assert main(["tokenize", seq_path, "--model", exported, "--out", tokens_path]) == 0
    doc = json.load(open(tokens_path))
    steps = len(doc["tokens"]["hand_left"])
    assert steps == 8 and doc["num_frames"] == 30
    assert len(doc["lm_ids"]) == 3 * steps + 2  # <HOI> (L R O) x W </HOI>
    out = str(tmp_path / "recon.npz")
    assert main(["detokenize", tokens_path, "--model", exported, "--object-from", seq_path,
                 "--out", out]) == 0
    rec = HOISequence.load(out).validate()
    assert rec.num_frames == 30 and rec.object_id == seq.object_id
    direct = TokenizerRuntime(exported).reconstruct(seq)
    np.testing.assert_allclose(rec.features(), direct.features(), atol=1e-5)


def test_detokenize_rejects_a_bad_tokens_file(exported, tmp_path, capsys):
    from hoigpt_ros.cli import main
    seq_path = synthetic_sequence(4, 16).save(str(tmp_path / "seq.npz"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(dict(format="hoigpt-tokens", tokens=dict(hand_left=[1]))))
    code = main(["detokenize", str(bad), "--model", exported, "--object-from", seq_path,
                 "--out", str(tmp_path / "r.npz")])
    assert code == 2 and "tokens.hand_right" in capsys.readouterr().err


@pytest.mark.parametrize("field,value", [("placement", [0.1, "x", 0.0]),
                                         ("num_frames", "many"), ("fps", "fast")])
def test_detokenize_names_a_bad_field_of_the_tokens_file(exported, tmp_path, capsys,
                                                         field, value):
    from hoigpt_ros.cli import main
    seq = synthetic_sequence(4, 16)
    seq_path = seq.save(str(tmp_path / "seq.npz"))
    tokens_path = str(tmp_path / "tokens.json")
    assert main(["tokenize", seq_path, "--model", exported, "--out", tokens_path]) == 0
    doc = json.load(open(tokens_path))
    doc[field] = value
    json.dump(doc, open(tokens_path, "w"))
    code = main(["detokenize", tokens_path, "--model", exported, "--object-from", seq_path,
                 "--out", str(tmp_path / "r.npz")])
    assert code == 2 and field in capsys.readouterr().err
