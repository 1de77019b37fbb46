"""The one registry helper: named things of one kind (tasks, agents, learners' layouts,
protocols, studies, executors). An unknown name is a `UserError` that lists the known ones."""

from __future__ import annotations

from typing import Generic, Iterator, Mapping, TypeVar

from curious_bench.core.errors import UserError

T = TypeVar("T")


def lookup(kind: str, name: str, items: Mapping[str, T]) -> T:
    """Looks a name up, with a one-line error for an unknown one.

    Args:
        kind: what the items are ("task", "agent", ...), for the error.
        name: the name to look up.
        items: the known items by name.

    Returns:
        `items[name]`.

    Raises:
        UserError: `name` is not in `items` (or is unhashable); the message names `kind` and
            every known name.
    """
    try:
        return items[name]
    except (KeyError, TypeError):  # TypeError: an unhashable "name"
        raise UserError(f"unknown {kind} {name!r}; known: {', '.join(items)}") from None


class Registry(Generic[T]):
    """Name -> item, in registration order; re-registering the same item is a no-op.

    Args:
        kind: what the items are ("task", "agent", ...), for error messages.
    """

    def __init__(self, kind: str):
        self.kind, self._items = kind, {}

    def register(self, name: str, item: T, *, overwrite: bool = False) -> T:
        """Registers `item` under `name`.

        Args:
            name: the key.
            item: the item; registering an equal item under its name again is a no-op.
            overwrite: replace another item already under `name`.

        Returns:
            `item`.

        Raises:
            UserError: `name` holds another item and `overwrite` is False.
        """
        if name in self._items and not overwrite and self._items[name] != item:
            raise UserError(f"{self.kind} {name!r} is already registered (give yours another "
                            f"name)")
        self._items[name] = item
        return item

    def get(self, name: str) -> T:
        """Looks `name` up (`lookup`: a `UserError` listing the known names if unknown).

        Args:
            name: the key.

        Returns:
            The item.
        """
        return lookup(self.kind, name, self._items)

    def names(self) -> list[str]:
        """Returns every name, in registration order."""
        return list(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)
