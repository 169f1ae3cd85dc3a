# A robot hand the retargeter knows.
string name                      # e.g. "allegro"
string[] sides                   # "left" and/or "right"
string[] joint_names             # actuated joints, in trajectory order
float64[] lower_limits           # rad (or m for prismatic joints)
float64[] upper_limits           # rad (or m)
