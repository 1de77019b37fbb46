"""The project's one error type for bad input, so the CLI can tell it from a bug.

`UserError` (a `ValueError`) is raised by validation: unknown names, bad budgets or seeds, a
foreign or missing store, an unwritable directory, a missing checkpoint. `curious-bench` prints
its first line and exits with status 2; any other exception is a bug and shows its traceback.
"""


class UserError(ValueError):
    """A bad input, reported to the user as one line."""
