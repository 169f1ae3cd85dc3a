"""SIGINT while goals run and wait: every client gets its answer, the node exits cleanly."""

import signal
import time

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from hoigpt_msgs.action import ExecuteHOI  # noqa: E402
from hoigpt_ros.cli.stress import hovering_plan  # noqa: E402

from .ros_process import RosClient, start_process, stop_process, wait_for_exit  # noqa: E402

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_cancels_goals_answers_clients_and_exits_cleanly(tmp_path, signum):
    ros = RosClient("shutdown_client")
    log = tmp_path / "plan_node.log"
    proc = start_process(["-m", "hoigpt_ros.nodes.plan_node"], ros.domain, str(log))
    client = ros.hoi_client()
    try:
        assert client.wait_until_ready(90.0), log.read_text()
        goal = client.make_goal(hovering_plan(900), robot_hand="allegro", dry_run=True)
        running = client.send(goal)
        waiting = [client.send(client.make_goal(hovering_plan(), robot_hand="allegro"))
                   for _ in range(3)]

        def verifying():
            client._advance(running)
            return "verifying" in running.stages or running.done
        assert client.spin_until(verifying, 60.0) and not running.done
        proc.send_signal(signum)
        signalled = time.monotonic()
        answers = client.wait([running] + waiting, 20.0)
        assert wait_for_exit(proc, 20.0), log.read_text()
        took = time.monotonic() - signalled
    finally:
        stop_process(proc)
        client.close()
        ros.close()
    for answer in answers:
        assert answer.status == "ABORTED", answer
        assert answer.error_code == ExecuteHOI.Result.CANCELED, answer
        assert "shutting down" in answer.error_message
    assert proc.returncode == 0 and took < 20.0
    text = log.read_text()
    for bad in ("Traceback", "InvalidHandle", "RCLError", "Exception"):
        assert bad not in text, text[-3000:]
