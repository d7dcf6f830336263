"""The MAML baseline (the paper's "MAML"): a policy meta-trained on source tasks near Δs_source,
then fine-tuned on the target, every gradient from the MJX simulator.

The policy is the paper's two-layer MLP (128 hidden units a layer, tanh). It maps a time feature
of each knot k of the shared action basis (``knots.KnotSpace``: τ_k and a few Fourier terms of
it) to that knot's action offset, A = clip(A_source + W · MLP(τ)), so it starts at A_source
(its last layer starts at zero). A "trajectory" is one rollout of the policy's actions with
Gaussian exploration noise on the offsets; the task loss is L_task / (goal - initial)² (an
untouched object costs 1), and its gradient dL/dA comes from the solver port's
``value_and_grad_batch`` (:class:`PortLoss`, a ``torch.autograd.Function``) chained into the
policy by autograd.

Meta-training (:func:`meta_train`), once per task: `source_tasks` Δs drawn with a fixed seed in
the scaled ball of radius `source_radius` around Δs_source, in (x, y, yaw); every epoch
- the task-level update: `inner_trajectories` trajectories per source task, one SGD step of the
  policy per task (``torch.func.grad`` over a stacked copy of the parameters per task), and
- the meta update: `meta_trajectories` trajectories per task with the adapted policies, one
  Adam step of the shared policy on their mean loss.
The simulator gives first derivatives only, so this is first-order MAML (the adapted
parameters' dependence on the shared ones through the inner gradient is dropped). All source
tasks go into one batched port call per phase: an epoch is 2 batched calls. The result is a
:class:`Checkpoint` under ``results/maml/<task>.pt`` (+ ``.json`` of its curves), which the
method loads when present and otherwise trains and saves (a line on stderr says which).

The run (:func:`run`) fine-tunes the meta-trained policy on Δs_target for `finetune_epochs`
Adam steps of `finetune_trajectories` trajectories each (one batched call each) and returns
its noise-free actions. N: `iterations` counts the fine-tuning steps; `iterations_offline` the
meta-training's, each epoch `source_tasks` task-level updates plus one meta update. The cost
account holds what the run simulated through the port: the fine-tuning, one rollout of the
final actions, and meta-training too where the run had to do it.
"""

from ros_difftransfer.methods.maml.checkpoint import Checkpoint, checkpoint_path, write_readme
from ros_difftransfer.methods.maml.config import MAMLConfig
from ros_difftransfer.methods.maml.method import load_or_train, run
from ros_difftransfer.methods.maml.train import finetune, meta_train

__all__ = [
    "Checkpoint",
    "MAMLConfig",
    "checkpoint_path",
    "finetune",
    "load_or_train",
    "meta_train",
    "run",
    "write_readme",
]
