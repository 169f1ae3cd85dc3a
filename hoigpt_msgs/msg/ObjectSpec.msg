# How a request names its object: a library id, or a mesh.
string object_id                 # id from ListObjects (e.g. "mug"); empty when mesh is given
shape_msgs/Mesh mesh             # object mesh in its canonical frame (m); used when object_id is empty
float32 scale                    # uniform scale applied to the object (0 or 1 = as given)
