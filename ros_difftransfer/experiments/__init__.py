"""The experiments: the held-out protocol, its report, the Q landscape and the benchmarks that print figures."""
