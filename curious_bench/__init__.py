"""curious_bench: a benchmark suite for intrinsically motivated modular multi-goal RL."""

__version__ = "0.1.0"
