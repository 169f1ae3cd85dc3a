"""hoigpt_ros.models."""
