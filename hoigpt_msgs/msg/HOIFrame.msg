# One frame of a hand-object interaction.
builtin_interfaces/Duration time_from_start  # time of this frame from the first frame (s)
HandPose left
HandPose right
ObjectPose object
