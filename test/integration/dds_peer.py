"""A peer process written for the DDS round-trip test.

It publishes an ``HOISequence`` on ``hoi_sequence`` (transient local), serves a
trivial ``caption_hoi`` service that describes the sequence it receives, and a
``generate_hoi`` action that builds a rest-pose sequence of the requested duration
frame by frame, streaming feedback and honouring cancellation. It carries no model.
"""

import sys
import time

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from hoigpt_msgs.action import GenerateHOI
from hoigpt_msgs.msg import HOISequence as HOISequenceMsg
from hoigpt_msgs.srv import CaptionHOI
from hoigpt_ros.core.errors import HOIError
from hoigpt_ros.core.sequence import rest_sequence
from hoigpt_ros.nodes import conversions as conv
from hoigpt_ros.nodes.spin import run_node

FRAME_PERIOD_S = 0.01


class DDSPeer(Node):
    def __init__(self) -> None:
        super().__init__("dds_peer")
        group = ReentrantCallbackGroup()
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.publisher = self.create_publisher(HOISequenceMsg, "hoi_sequence", qos)
        seq = rest_sequence(15, object_id="box")
        seq.captions = ["peer sequence"]
        seq.left[:, 0] = np.linspace(0.0, 0.3, 15)
        self.publisher.publish(conv.sequence_to_msg(seq, self.get_clock().now().to_msg()))
        self.create_service(CaptionHOI, "caption_hoi", self.on_caption, callback_group=group)
        self.action = ActionServer(
            self, GenerateHOI, "generate_hoi", execute_callback=self.on_generate,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=lambda handle: CancelResponse.ACCEPT, callback_group=group)

    def on_caption(self, request, response):
        try:
            seq = conv.msg_to_sequence(request.sequence)
        except HOIError as exc:
            response.error_code, response.error_message = exc.code, exc.message
            return response
        response.error_code = CaptionHOI.Response.SUCCESS
        response.captions = [f"{seq.num_frames} frames with the {seq.object_id or 'object'}"]
        return response

    def on_generate(self, handle):
        goal = handle.request
        result = GenerateHOI.Result()
        if goal.duration <= 0 or goal.duration > 60:
            handle.abort()
            result.error_code = GenerateHOI.Result.INVALID_INPUT
            result.error_message = f"duration: must be in (0, 60] s, got {goal.duration}"
            return result
        total = int(round(goal.duration * 30))
        feedback = GenerateHOI.Feedback(tokens_total=total, stage="generating")
        for i in range(total):
            if handle.is_cancel_requested:
                handle.canceled()
                result.error_code = GenerateHOI.Result.CANCELED
                result.error_message = f"canceled after {i} of {total} frames"
                return result
            feedback.tokens_generated = i + 1
            handle.publish_feedback(feedback)
            time.sleep(FRAME_PERIOD_S)
        seq = rest_sequence(total, object_id=goal.object.object_id)
        seq.captions = [goal.text]
        result.sequences = [conv.sequence_to_msg(seq, self.get_clock().now().to_msg())]
        result.error_code = GenerateHOI.Result.SUCCESS
        handle.succeed()
        return result


def main() -> int:
    return run_node(DDSPeer, "dds_peer")


if __name__ == "__main__":
    sys.exit(main())
