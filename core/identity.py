"""Trial identity under growing configs: fields added after trials exist.

A trial's id hashes its fully resolved config (`protocol.resolved_config`), so a config class
that gains a field would change every existing id: stores would rerun finished trials and
orphan their checkpoints. A field added later is declared with `added_field(default)`, which
also freezes its *legacy* value, the behaviour every trial before the field had: while the
field holds that value it is left out of the resolved config (earlier trials keep their ids),
and with any other value it is in (a different trial). The legacy value is stored apart from
the default, so changing the default later cannot make new trials take old trials' ids.
Removing a field needs `IDENTITY_VERSION` bumped (the golden ids in tests/test_protocol.py pin
it). Names are data: a class's name in an identity (`named`) and a field's (`renamed_field`), so
a class can be renamed or moved, and a field renamed, without moving an id.
"""

from __future__ import annotations

import dataclasses
from typing import Any

IDENTITY_VERSION = 1
_ADDED = "curious_bench.added_field"
_NAME = "__identity_name__"
_STORED_AS = "curious_bench.stored_as"


def named(name: str):
    """Class decorator: names a config class in trial identities.

    The name holds whatever the class is called or wherever it lives, so renaming or moving
    the class moves no id. Every config class in a shipped trial's resolved config declares one.

    Args:
        name: the class's name in trial identities.

    Returns:
        (Callable[[type], type]): the decorator; it returns the class itself.
    """
    def declare(cls):
        setattr(cls, _NAME, name)
        return cls
    return declare


def type_name(obj: Any) -> str:
    """The name of `obj`'s class in trial identities.

    Args:
        obj: a config.

    Returns:
        The class's own `named` declaration (a subclass's is not its parent's: it is another
            config), else its class name (a plug-in's config that declares none).
    """
    return type(obj).__dict__.get(_NAME, type(obj).__name__)


def added_field(default: Any, *, legacy: Any = None, **metadata: Any) -> Any:
    """A dataclass field added to a config after trials exist (see the module docstring).

    While the field holds its legacy value it is left out of the resolved config, so earlier
    trials keep their ids.

    Args:
        default: the field's default.
        legacy: the value that reproduces the behaviour before the field existed (None:
            `default`); stored apart, so changing the default later moves no id.
        **metadata: the field's other metadata (a CLI help text, say).

    Returns:
        The `dataclasses.field`.
    """
    return dataclasses.field(default=default,
                             metadata={**metadata, _ADDED: default if legacy is None else legacy})


def renamed_field(stored_as: str, default: Any, **metadata: Any) -> Any:
    """A dataclass field renamed after trials exist.

    Args:
        stored_as: its name then, which stays its name in trial identities.
        default: the field's default.
        **metadata: the field's other metadata.

    Returns:
        The `dataclasses.field`.
    """
    return dataclasses.field(default=default, metadata={**metadata, _STORED_AS: stored_as})


def stored_name(f: dataclasses.Field) -> str:
    """A field's name in trial identities (and in stored resolved configs).

    Args:
        f: the field.

    Returns:
        Its `renamed_field` name, else its own.
    """
    return f.metadata.get(_STORED_AS, f.name)


def in_identity(obj: Any, f: dataclasses.Field) -> bool:
    """Whether a field of a dataclass instance belongs in its resolved config.

    Args:
        obj: the dataclass instance.
        f: one of its fields.

    Returns:
        False only for an `added_field` at its legacy value.
    """
    return not (_ADDED in f.metadata and getattr(obj, f.name) == f.metadata[_ADDED])


def identity_repr(obj: Any) -> str:
    """`repr(obj)` as it read before its added fields existed.

    Records written by older code hold such reprs.

    Args:
        obj: a dataclass instance.

    Returns:
        `Name(field=value, ...)` under identity names, added fields at their legacy values
            left out.
    """
    fields = ", ".join(f"{stored_name(f)}={getattr(obj, f.name)!r}" for f in dataclasses.fields(obj)
                       if f.repr and in_identity(obj, f))
    return f"{type_name(obj)}({fields})"
