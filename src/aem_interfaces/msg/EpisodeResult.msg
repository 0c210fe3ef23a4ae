# Summary of one finished episode: published once, when the episode ends.

std_msgs/Header header  # stamp: simulated time the episode ended (s); frame_id unused
string environment      # environment name (file stem in khepera_sim/environments)
uint64 seed             # noise-stream seed used for the episode
uint64 episode          # episode index used for the noise stream
uint32 length           # number of actions taken (steps), <= s_max
bool escaped            # true once the odometry distance from the start exceeded 0.1 m
bool homed              # true if the robot escaped and then came back within 0.1 m
uint8[] actions         # the action sequence, each 1..4, length == length
