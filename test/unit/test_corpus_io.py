"""On-disk corpus round trip and the window dataset."""

import json
import os

import numpy as np
import pytest

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.core.sequence import HOISequence, rest_sequence
from hoigpt_ros.data.corpus_io import CorpusReader, write_corpus
from hoigpt_ros.data.windows import WindowDataset, mirror_hand_feature, window_starts

pytestmark = pytest.mark.unit


def _sequences(count, seed=0):
    rng = np.random.default_rng(seed)
    clouds = [rng.normal(size=(1024, 3)) for _ in range(2)]
    out = []
    for i in range(count):
        n = int(rng.integers(10, 90))
        seq = HOISequence(
            left=rng.normal(size=(n, 99)), right=rng.normal(size=(n, 99)),
            object=rng.normal(size=(n, 10)), object_id=f"obj{i % 3}",
            captions=[f"Lift the obj{i % 3} with right hand.", f"caption {i}"],
            contact=rng.random((n, 2)) > 0.5, hand_scale=[1.0, 0.9 + 0.01 * i],
            hand_shape=rng.normal(size=(2, 10)),
            object_points=clouds[i % 2] if i % 4 else None,
            object_normals=clouds[(i + 1) % 2] if i % 4 else None,
            meta=dict(id=f"s{i:03d}", split=["train", "val", "test", "unseen_object"][i % 4],
                      segments=[dict(verb="lift", start=0, end=n, hands="right")],
                      heldout_captions=[f"held {i}"], object_spec=dict(kind="box", size=[
                          0.1, 0.2, 0.3 + i]), note=f"n{i}"))
        out.append(seq)
    return out


def _assert_same(a, b):
    for name in ("left", "right", "object", "contact", "time", "hand_scale", "hand_shape"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("object_points", "object_normals"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None)
        if x is not None:
            np.testing.assert_array_equal(x, y)
    assert a.fps == b.fps and a.object_id == b.object_id and a.captions == b.captions
    assert a.meta == b.meta


def test_round_trip_exact_across_shards(tmp_path):
    seqs = _sequences(11)
    manifest = write_corpus(iter(seqs), str(tmp_path / "c"), shard_size=4,
                            manifest_extra=dict(seed=7, generator=dict(name="t", version="1")))
    assert manifest["counts"]["sequences"] == 11 and manifest["counts"]["shards"] == 3
    assert manifest["splits"] == dict(train=3, val=3, test=3, unseen_object=2)
    assert sorted(os.listdir(tmp_path / "c")) == [
        "captions.json", "manifest.json", "shard-00000.npz", "shard-00001.npz",
        "shard-00002.npz"]
    reader = CorpusReader(str(tmp_path / "c"))
    assert reader.manifest["seed"] == 7 and reader.manifest["fps"] == 30.0
    assert len(reader) == 11
    for seq in seqs:
        _assert_same(seq, reader.get(seq.meta["id"]))
    assert reader.ids("val") == ["s001", "s005", "s009"]
    assert [s.meta["id"] for s in reader.iter("unseen_object")] == ["s003", "s007"]
    # shards load without pickle
    with np.load(tmp_path / "c" / "shard-00000.npz", allow_pickle=False) as z:
        assert z["cloud_offsets"][-1] == 2048  # two distinct clouds stored once each


def test_captions_json_fields(tmp_path):
    write_corpus(_sequences(2), str(tmp_path))
    entries = json.loads((tmp_path / "captions.json").read_text())
    assert entries["s001"]["split"] == "val"
    assert entries["s001"]["heldout_captions"] == ["held 1"]
    assert entries["s001"]["object_spec"]["kind"] == "box"
    assert entries["s001"]["segments"][0]["verb"] == "lift"


def test_writer_rejects_bad_input(tmp_path):
    seqs = _sequences(2)
    seqs[1].meta["id"] = seqs[0].meta["id"]
    with pytest.raises(InvalidInput, match="duplicate"):
        write_corpus(seqs, str(tmp_path / "a"))
    seqs = _sequences(1)
    seqs[0].meta["split"] = "holdout"
    with pytest.raises(InvalidInput, match="split"):
        write_corpus(seqs, str(tmp_path / "b"))
    write_corpus(_sequences(1), str(tmp_path / "c"))
    with pytest.raises(InvalidInput, match="already holds"):
        write_corpus(_sequences(1), str(tmp_path / "c"))


def test_reader_errors(tmp_path):
    with pytest.raises(InvalidInput, match="manifest.json") as err:
        CorpusReader(str(tmp_path))
    assert err.value.field == "manifest"
    write_corpus(_sequences(1), str(tmp_path / "c"))
    reader = CorpusReader(str(tmp_path / "c"))
    with pytest.raises(InvalidInput, match="unknown sequence id"):
        reader.get("nope")
    with pytest.raises(InvalidInput, match="split"):
        reader.ids("training")


def test_window_dataset_windows_padding_and_clouds(tmp_path):
    seqs = _sequences(8)
    write_corpus(seqs, str(tmp_path))
    ds = WindowDataset(CorpusReader(str(tmp_path)), "train", window=32, stride=8)
    train = [s for s in seqs if s.meta["split"] == "train"]
    assert ds.num_sequences == len(train)
    expected = sum(len(window_starts(s.num_frames, 32, 8)) for s in train)
    assert len(ds) == expected
    for k in range(len(ds)):
        item = ds[k]
        seq = train[int(item["seq_index"])]
        start, real = int(item["start"]), int(item["mask"].sum())
        assert item["features"].shape == (32, 208) and item["features"].dtype.is_floating_point
        assert real == min(32, seq.num_frames - start)
        np.testing.assert_array_equal(item["features"][:real].numpy(),
                                      seq.features()[start:start + real])
        if real < 32:  # padding repeats the last real frame
            np.testing.assert_array_equal(item["features"][real:].numpy(),
                                          np.repeat(seq.features()[-1:], 32 - real, 0))
        assert item["object_points"].shape == (1024, 3)
        assert bool(item["has_points"]) == (seq.object_points is not None)


def test_window_dataset_mirror_left_and_sequences_source():
    seq = rest_sequence(40)
    seq.left[:, :3] = [0.1, 0.2, 0.3]
    ds = WindowDataset([seq], None, window=16, stride=16, mirror_left=True)
    feats = ds[0]["features"].numpy()
    np.testing.assert_allclose(feats[0, :3], [0.1, -0.2, 0.3])
    np.testing.assert_allclose(feats[0, 99:], seq.features()[0, 99:])
    np.testing.assert_allclose(mirror_hand_feature(mirror_hand_feature(seq.left)), seq.left)
    assert len(ds) == len(window_starts(40, 16, 16)) == 3
    with pytest.raises(InvalidInput):
        WindowDataset([seq], None, window=0)
