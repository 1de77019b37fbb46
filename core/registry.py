"""The one registry helper: named things of one kind (tasks, agents, learners' layouts,
protocols, studies, executors). An unknown name is a `UserError` that lists the known ones."""

from __future__ import annotations

from typing import Generic, Iterator, Mapping, TypeVar

from curious_bench.core.errors import UserError

T = TypeVar("T")


def lookup(kind: str, name: str, items: Mapping[str, T]) -> T:
    """`items[name]`, or a one-line UserError naming `kind` and every known name."""
    try:
        return items[name]
    except (KeyError, TypeError):  # TypeError: an unhashable "name"
        raise UserError(f"unknown {kind} {name!r}; known: {', '.join(items)}") from None


class Registry(Generic[T]):
    """Name -> item, in registration order; re-registering the same item is a no-op."""

    def __init__(self, kind: str):
        self.kind, self._items = kind, {}

    def register(self, name: str, item: T, *, overwrite: bool = False) -> T:
        if name in self._items and not overwrite and self._items[name] != item:
            raise UserError(f"{self.kind} {name!r} is already registered (give yours another "
                            f"name)")
        self._items[name] = item
        return item

    def get(self, name: str) -> T:
        return lookup(self.kind, name, self._items)

    def names(self) -> list[str]:
        return list(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)
