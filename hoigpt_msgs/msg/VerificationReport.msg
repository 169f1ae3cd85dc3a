# Outcome of replaying a plan in MuJoCo.
std_msgs/Header header
bool passed                      # true only when every check passed
string hand                      # robot hand name (e.g. "allegro")
VerificationCheck[] checks       # every check, passed or not
float64 timestep                 # simulation time step (s)
float64 sim_time                 # simulated duration (s)
float64 wall_time                # wall-clock time of the replay (s)
string summary                   # one line naming each failed check with value and threshold
