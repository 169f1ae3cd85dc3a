"""hoigpt_ros.runtime."""
