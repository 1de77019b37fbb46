"""Trial identity under growing configs: fields added after trials exist.

A trial's id hashes its fully resolved config (`protocol.resolved_config`), so a config class
that gains a field would change every existing id: stores would rerun finished trials and
orphan their checkpoints. A field added later is declared with `added_field`; while it holds its
default it is left out of the resolved config (earlier trials keep their ids), and once set it
is in (a different trial). Removing or renaming a field, or changing a default, needs
`IDENTITY_VERSION` bumped instead (the golden ids in tests/test_protocol.py pin it).
"""

from __future__ import annotations

import dataclasses
from typing import Any

IDENTITY_VERSION = 1
_ADDED = "curious_bench.added_field"


def added_field(default: Any) -> Any:
    """A dataclass field added to a config after trials exist (see the module docstring)."""
    return dataclasses.field(default=default, metadata={_ADDED: True})


def in_identity(obj: Any, f: dataclasses.Field) -> bool:
    """Whether field `f` of dataclass instance `obj` belongs in its resolved config."""
    return not (f.metadata.get(_ADDED) and getattr(obj, f.name) == f.default)
