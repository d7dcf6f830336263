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
uint32 rollouts             # forward simulations of T steps (those inside gradients included)
float64 distance            # d of the C-engine replay of the final actions, in distance_unit
float64 distance_mjx        # d of the optimiser's own (MJX) rollout of them
string distance_unit        # "deg" or "m"
float64 wall_s
string reason               # why the run ended: reached target, budget exhausted, stopped, ...
string params_yaml          # every hyper-parameter of the run
uint64 forward_steps        # cost account: control steps simulated forward
uint64 backward_steps       # control steps differentiated backward
uint32 gradient_evals       # value_and_grad evaluations
uint32 batched_calls        # calls into the simulator (a batch of B counts once)
float64 sim_s               # seconds spent inside those calls
uint32 iterations_offline   # N spent before the run and shared by many runs (MAML's meta-training)
uint32 resumed              # attempts carried over from a checkpoint (the run went on after a peer died)
string benchmark            # the benchmark's element that also judged the run ("": the task has no such judge)
bool benchmark_success      # the benchmark's own success rule on a replay in its unmodified model
float64 benchmark_distance  # that replay's distance to the benchmark's goal (NaN without a judge)
string[] limit_names        # the robot's limits the final actions are measured against (below)
float64[] limit_ratios      # the largest ratio to each (1: at the limit; above 1: a real robot refuses
                            # the motion): position, velocity, acceleration, jerk of the commanded
                            # motion; arm_velocity, arm_acceleration of the arm in the C replay
