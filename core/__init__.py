"""The foundation every layer shares, below all three (`tasks/`, `baselines/` and the harness
in `curious_bench/`): the user-error type (`errors`), named registries (`registry`), trial
identity under growing configs (`identity`) and the goal size (`goals`). It imports nothing
else of the project."""
