# A library object a request may name.
string object_id
string name                      # noun used in captions
string category
bool articulated
float32 articulation_min         # rad
float32 articulation_max         # rad
geometry_msgs/Vector3 size       # bounding box extent at articulation 0 (m)
