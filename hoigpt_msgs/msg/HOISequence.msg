# A hand-object interaction sequence. header.frame_id is the world frame (z up, table at z = 0).
std_msgs/Header header
float32 fps                      # frames per second (Hz)
string object_id                 # library object id, or a user label for a mesh object
string object_spec_json          # object parameters (JSON) so the exact object can be rebuilt
HOIFrame[] frames
string[] captions                # zero or more descriptions of the sequence
