"""JAX and MJX: the differentiable simulator, its exported traces, lockstep batches, transferStep and sampling."""
