"""The path search over sub-tasks: the result of a run, the solver port, the Q-network and Algorithm 2."""
