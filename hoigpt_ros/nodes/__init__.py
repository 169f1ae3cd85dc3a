"""hoigpt_ros.nodes."""
