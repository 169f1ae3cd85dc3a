# The object in one frame.
geometry_msgs/Pose pose    # object canonical frame (origin at the base centre, z up) in the parent frame (m)
float32 articulation       # revolute articulation angle (rad), 0 = closed; 0 for rigid objects
