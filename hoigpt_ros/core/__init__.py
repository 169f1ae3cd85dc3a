"""ROS-free, torch-optional core: rotations, the HOI sequence type, hands, objects, geometry."""
