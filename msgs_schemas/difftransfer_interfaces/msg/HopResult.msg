# The outcome of one transferStep of a batch (TransferSteps): what TransferStep's response holds.
bool success                # the sub-task was reached (judged by replay)
float64 loss
float64 distance
uint32 iterations
uint32 nonfinite_gradients
uint32 gradient_evals       # value_and_grads among the iterations
uint32 rollouts             # forward simulations (gradients' included, and the judging replay)
uint32 batched_calls        # the batched calls this step took part in
string reason               # converged, n_epoch reached, zero gradient, stopped, non-finite gradients
ActionSequence actions
