"""hoigpt_ros.data."""
