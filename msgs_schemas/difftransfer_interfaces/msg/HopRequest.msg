# One transferStep of a batch (TransferSteps): what TransferStep's request holds.
ActionSequence initial      # A_init; its delta is the sub-task it solved
float64[] delta_next        # the sub-task to adapt to (6)
uint32 n_epoch              # 0: the node's parameter
float64 learning_rate       # 0: the node's parameter
float64 eps_t               # 0: the node's parameter
uint32 knots                # 0: the node's parameter
bool sampling               # false: the paper's gradient step; true: sample where the gradient is zero
uint32 population           # sampling: rollouts per batched call (0: the default)
uint32 elites               # sampling: CEM elites (0: the default)
float64 sigma               # sampling: perturbation σ, joint-target rad per knot (0: the default)
uint32 line_steps           # sampling: step sizes tried on the gradient's line (0: the default)
uint64 seed                 # sampling: the step's random seed
