# The outcome of one transfer run, judged by replaying the final actions.
std_msgs/Header header
string task
string method
int64 seed
float64[] delta_target
bool success
uint32 iterations           # N: gradient iterations over all hops
uint32 subtasks             # accepted hops
uint32 rejected             # rejected candidates
uint32 rollouts             # simulated rollouts
float64 distance            # d of the C-engine replay of the final actions, in distance_unit
float64 distance_mjx        # d of the optimiser's own (MJX) rollout of them
string distance_unit        # "deg" or "m"
float64 wall_s
string reason               # why the run ended: reached target, budget exhausted, stopped, ...
string params_yaml          # every hyper-parameter of the run
