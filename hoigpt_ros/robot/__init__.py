"""hoigpt_ros.robot."""
