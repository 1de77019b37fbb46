"""The foundation every layer shares, below all three (`tasks/`, `baselines/` and the harness
in `curious_bench/`): the user-error type (`errors`), named registries (`registry`) and trial
identity under growing configs (`identity`). It imports nothing else of the project."""
