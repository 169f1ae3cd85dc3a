"""`hoigpt serve --sim` (the bring-up of the launch files, as child processes) over real DDS:
every node ready, language in through `execute_hoi`, `hoigpt plan` against it, captions,
and SIGINT stopping every node cleanly."""

import signal
import subprocess
import sys

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from hoigpt_ros.cli.stress import hovering_plan  # noqa: E402
from hoigpt_ros.nodes.bringup import bringup_nodes  # noqa: E402

from .ros_process import REPO, DomainClaim, RosClient, ros_env, start_process, stop_process, \
    wait_for_exit  # noqa: E402

pytestmark = pytest.mark.integration
NODES = [spec.name for spec in bringup_nodes(sim=True)]


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    ros = RosClient("serve_test_client")
    client = ros.hoi_client()
    log = tmp_path_factory.mktemp("serve") / "serve.log"
    proc = start_process(["-m", "hoigpt_ros", "serve", "--sim", "rate_factor:=2.0"],
                         ros.domain, str(log))

    def all_ready() -> bool:
        said = {name.rsplit("/", 1)[-1]: s.get("state") for name, s in client.statuses.items()}
        return all(said.get(n) == "ready" for n in NODES) or proc.poll() is not None
    assert client.spin_until(all_ready, 240.0) and proc.poll() is None, log.read_text()[-4000:]
    assert client.wait_until_ready(60.0), log.read_text()[-4000:]
    yield {"ros": ros, "client": client, "proc": proc, "log": log}
    stop_process(proc, 40.0)
    client.close()
    ros.close()


def test_text_goal_through_the_bringup_reports_every_sample(served):
    client = served["client"]
    answer = client.execute(client.make_goal(text="lift the box with your right hand",
                                             object_id="box", robot_hand="allegro",
                                             dry_run=True), timeout=300.0)
    assert answer.error_code in (0, 5), answer.error_message  # SUCCESS or VERIFICATION_FAILED
    assert 1 <= len(answer.result.attempts) <= 4
    assert "generating" in answer.stages and "verifying" in answer.stages


def test_hoigpt_plan_cli_talks_to_the_planner(served):
    out = subprocess.run(
        [sys.executable, "-m", "hoigpt_ros", "plan", "raise the box using the right hand",
         "--object", "box", "--dry-run", "--domain", str(served["ros"].domain), "--wait",
         "30"], env=ros_env(served["ros"].domain), cwd=REPO, capture_output=True, text=True,
        timeout=400)
    assert out.returncode in (0, 1), out.stdout + out.stderr  # a plan, or the gate refused
    assert "generating (sample 1)" in out.stdout and "sample 1 of" in out.stdout, out.stdout
    assert ("dry run, not published" in out.stdout) == (out.returncode == 0)


def test_captions_from_the_generator_and_a_given_sequence_goes_to_the_hand(served):
    client = served["client"]
    caption = client.caption(hovering_plan(60), timeout=120.0)
    assert caption.ok and caption.captions and caption.captions[0].strip(), caption
    answer = client.execute(client.make_goal(hovering_plan(30), robot_hand="allegro"))
    assert answer.ok and answer.published, answer.error_message


def test_plan_with_no_planner_says_how_to_start_one():
    empty = DomainClaim()  # a domain of its own: nothing serves there
    try:
        out = subprocess.run([sys.executable, "-m", "hoigpt_ros", "plan", "lift the box",
                              "--wait", "2", "--domain", str(empty.domain)],
                             env=ros_env(empty.domain), cwd=REPO, capture_output=True,
                             text=True, timeout=120)
    finally:
        empty.release()
    assert out.returncode == 2 and "hoigpt serve" in out.stderr, out.stderr


def test_sigint_stops_every_node_cleanly(served):
    proc = served["proc"]
    proc.send_signal(signal.SIGINT)
    assert wait_for_exit(proc, 60.0), "hoigpt serve did not stop"
    text = served["log"].read_text()
    assert proc.returncode == 0, text[-3000:]
    stopped = text[text.rindex("serve: stopped ("):]
    assert all(f"{name} 0" in stopped for name in NODES), stopped
    assert "Traceback" not in text, text[-3000:]
