# One action taken by the behaviour node: published once per control period.

std_msgs/Header header  # stamp: simulated time the action was taken (s); frame_id unused
uint32 episode          # the behaviour node's episode counter (1, 2, ... since it started);
                        # EpisodeResult.episode carries the noise-stream episode index
uint32 step             # 0-based action index t within the episode (one per 0.1 s period)
uint8 state             # observed state, 0..71 (distance_state * 9 + light_state)
uint8 action            # action taken, 1..4 (A1 forward, A2 left, A3 right, A4 half turn)
