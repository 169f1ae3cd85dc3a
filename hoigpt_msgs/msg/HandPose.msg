# One hand in one frame, MANO topology (16 joints).
uint8 SIDE_LEFT=0
uint8 SIDE_RIGHT=1

uint8 side                      # SIDE_LEFT or SIDE_RIGHT
bool present                    # false when the hand is absent in this frame
geometry_msgs/Pose wrist        # wrist joint pose in the parent frame (m, unit quaternion)
float32[45] finger_axis_angle   # 15 local finger joint rotations, MANO order, axis-angle (rad)
float32[10] shape               # hand shape coefficients (MANO betas; zeros when unused)
float32 scale                   # hand size relative to the template (1.0 = template)
bool in_contact                 # hand touches the object in this frame
geometry_msgs/Point[] keypoints # optional: 21 keypoints, MANO order (m), empty when not given
