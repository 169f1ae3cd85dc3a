# One pass/fail check of the MuJoCo verification gate.
string name                      # e.g. "max_penetration_object"
string side                      # "left", "right" or "" for the whole plan
float64 value                    # measured value, in unit
float64 threshold                # threshold, in unit
string unit                      # e.g. "m", "rad/s", "fraction"
bool passed
