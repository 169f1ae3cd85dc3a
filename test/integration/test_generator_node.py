"""The generator node as a separate process over real Fast DDS, driven through HOIClient.

Generation (feedback, published sequence and markers), captioning, completion, inline
meshes, malformed goals rejected with reasons, cancel between tokens, SIGINT. The node
runs the shipped default language model.
"""

import json
import math
import signal

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from hoigpt_msgs.msg import HOISequence as HOISequenceMsg  # noqa: E402
from hoigpt_ros.core.errors import (CANCELED, INVALID_INPUT, SUCCESS,  # noqa: E402
                                    UNKNOWN_OBJECT)
from hoigpt_ros.resources import share_path  # noqa: E402
from hoigpt_ros.runtime.facade import Runtime  # noqa: E402

from .ros_process import RosClient, start_process, stop_process, wait_for_exit  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.skipif(
    not Runtime().has_language_model, reason="no default language model in models/default")]
PROMPT = "pick up the mug with the right hand"
LONG_S = 20.0  # a generation long enough to cancel while its tokens stream


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    ros = RosClient("generator_test_client")
    client = ros.hoi_client()
    seqs, marks = [], []
    ros.node.create_subscription(HOISequenceMsg, "hoi_sequence", seqs.append, 10)
    ros.node.create_subscription(MarkerArray, "hoi_markers", marks.append, 10)
    work = tmp_path_factory.mktemp("generator")
    log = str(work / "generator_node.log")
    params = share_path("config", "generator_node.yaml")  # the shipped file, then overrides
    proc = start_process(["-m", "hoigpt_ros.nodes.generator_node", "--ros-args",
                          "--params-file", str(params), "-p", "queue_length:=8", "-p",
                          "feedback_period_s:=0.0", "-p", f"mesh_dir:={work / 'meshes'}"],
                         ros.domain, log)
    assert client.wait_for_generator(120.0), open(log).read()
    first = client.generate(PROMPT, "mug", duration=2.0, seed=1)
    assert first.ok, (first.status, first.error_message, open(log).read()[-3000:])
    yield {"ros": ros, "client": client, "proc": proc, "log": log, "work": work,
           "sequences": seqs, "markers": marks, "first": first}
    assert stop_process(proc) == 0, open(log).read()[-3000:]
    client.close()
    ros.close()


def test_ready_status_describes_the_generator(gen):
    status = next(s for n, s in gen["client"].statuses.items()
                  if n.endswith("/hoigpt_generator"))
    assert status["state"] == "ready" and status["queue_length"] == 8
    assert status["limits"]["max_samples"] == 4 and status["backend"]
    ids = {o.object_id for o in gen["client"].list_objects()}
    assert {"box", "mug", "laptop"} <= ids


def test_generate_streams_tokens_and_publishes_sequence_and_markers(gen):
    client, feedback = gen["client"], []
    answer = client.generate(PROMPT, "mug", duration=2.0, seed=2, num_samples=2,
                             feedback_callback=feedback.append)
    assert answer.ok, answer.error_message
    assert len(answer.sequences) == 2
    seq = answer.core_sequences()[0]
    assert seq.num_frames == 60 and seq.object_id == "mug" and seq.captions == [PROMPT]
    tokens = [f for f in feedback if f.stage == "language_model" and f.tokens_generated]
    assert tokens and tokens[-1].tokens_total >= tokens[-1].tokens_generated > 0
    assert {f.sample_index for f in tokens} == {0, 1}
    assert feedback[-1].stage == "publishing" and answer.stages[-1] == "publishing"

    def both_drawn() -> bool:
        return any(m.ns.startswith("sample_1/") for a in gen["markers"] for m in a.markers)

    assert client.spin_until(lambda: len(gen["sequences"]) >= 3 and both_drawn(), 10.0)
    assert len(gen["sequences"][-1].frames) == 60
    assert gen["sequences"][-1].header.frame_id == "world"
    latest = gen["markers"][-1].markers
    assert latest[0].action == Marker.DELETEALL
    kinds = {m.type for m in latest[1:]}
    assert {Marker.SPHERE_LIST, Marker.LINE_LIST, Marker.TRIANGLE_LIST} <= kinds
    assert {m.ns.split("/")[0] for m in latest[1:]} == {"sample_0", "sample_1"}
    assert all(m.header.frame_id == "world" for m in latest[1:])


def test_caption_answers_a_sentence(gen):
    answer = gen["client"].caption(gen["first"].sequences[0])
    assert answer.ok, answer.error_message
    assert len(answer.caption.split()) >= 2


def test_complete_predicts_the_rest(gen):
    feedback = []
    answer = gen["client"].complete(gen["first"].sequences[0], "predict", seed=3,
                                    feedback_callback=feedback.append)
    assert answer.ok, answer.error_message
    done = answer.core_sequence()
    assert done.num_frames == 60 and done.object_id == "mug"
    assert [f.stage for f in feedback] == ["language_model", "publishing"]


def test_an_inline_mesh_is_accepted(gen):
    import trimesh

    box = trimesh.creation.box(extents=(0.06, 0.06, 0.1))
    answer = gen["client"].generate("pick up the box with the right hand",
                                    mesh=(box.vertices, box.faces), duration=1.0)
    assert answer.ok, answer.error_message
    spec = json.loads(answer.sequences[0].object_spec_json)
    assert spec["kind"] == "mesh" and spec["path"].startswith(str(gen["work"] / "meshes"))


def _with_spec(msg, spec):
    msg.object_spec_json = json.dumps(spec)
    return msg


def test_malformed_goals_are_rejected_and_the_node_stays_up(gen):
    client = gen["client"]
    base = gen["first"].sequences[0]
    outside = _with_spec(HOISequenceMsg(header=base.header, fps=base.fps, object_id="x",
                                        frames=base.frames),
                         {"kind": "mesh", "path": "/etc/hostname"})
    flat = client.mesh_msg(np.zeros((3, 3)), [])
    goals = {
        "empty text": (dict(text="  ", object_id="mug"), INVALID_INPUT),
        "100k text": (dict(text="a" * 100000, object_id="mug"), INVALID_INPUT),
        "unknown object": (dict(text=PROMPT, object_id="unicorn"), UNKNOWN_OBJECT),
        "no object": (dict(text=PROMPT), UNKNOWN_OBJECT),
        "NaN duration": (dict(text=PROMPT, object_id="mug", duration=math.nan),
                         INVALID_INPUT),
        "long duration": (dict(text=PROMPT, object_id="mug", duration=1e6), INVALID_INPUT),
        "inf temperature": (dict(text=PROMPT, object_id="mug", temperature=math.inf),
                            INVALID_INPUT),
        "many samples": (dict(text=PROMPT, object_id="mug", num_samples=1000),
                         INVALID_INPUT),
        "mesh without triangles": (dict(text=PROMPT, mesh=flat), INVALID_INPUT),
    }
    flights = {k: client.send_generate(**fields) for k, (fields, _) in goals.items()}
    flights["mesh outside the roots"] = client.send_complete(outside, "predict")
    codes = dict({k: code for k, (_, code) in goals.items()},
                 **{"mesh outside the roots": INVALID_INPUT})
    answers = dict(zip(flights, client.wait(flights.values(), 30.0)))
    for name, answer in answers.items():
        assert answer.status == "REJECTED", (name, answer.status, answer.error_message)
        assert answer.error_code == codes[name], (name, answer.error_message)
    assert "not an allowed file" in answers["mesh outside the roots"].error_message
    refused = client.caption(outside)
    assert refused.error_code == INVALID_INPUT and not refused.captions
    assert gen["proc"].poll() is None
    assert client.generate(PROMPT, "mug", duration=1.0).ok  # a valid goal afterwards


def test_cancel_between_tokens_ends_canceled(gen):
    client = gen["client"]
    running = client.send_generate(PROMPT, "mug", duration=LONG_S, seed=4)
    waiting = client.send_generate(PROMPT, "mug", duration=LONG_S, seed=5)
    assert client.spin_until(lambda: running.feedback is not None
                             and running.feedback.tokens_generated > 0, 60.0)
    assert client.cancel(waiting) is not None
    assert client.cancel(running) is not None
    answers = client.wait([running, waiting], 30.0)
    for answer in answers:
        assert answer.status == "CANCELED" and answer.error_code == CANCELED, answer
    assert running.feedback.tokens_generated < running.feedback.tokens_total
    assert client.generate(PROMPT, "mug", duration=1.0).error_code == SUCCESS


def test_sigint_answers_the_running_goal_and_exits_cleanly(gen):
    client, proc = gen["client"], gen["proc"]
    flight = client.send_generate(PROMPT, "mug", duration=LONG_S, seed=6)
    assert client.spin_until(lambda: flight.feedback is not None
                             and flight.feedback.tokens_generated > 0, 60.0)
    proc.send_signal(signal.SIGINT)
    answer = client.wait([flight], 30.0)[0]
    assert answer.error_code == CANCELED and "shutting down" in answer.error_message
    assert wait_for_exit(proc, 30.0) and proc.returncode == 0, open(gen["log"]).read()[-3000:]
    log = open(gen["log"]).read()
    assert "Traceback" not in log and "InvalidHandle" not in log
