"""A registry of named objects: the limit kinds and the risk measures of the formulation.

Each object is registered once under its ``name``; a study's names are looked up once, when the
formulation is built, so that no code downstream dispatches on strings.
"""

from __future__ import annotations

from typing import Protocol, TypeVar


class Named(Protocol):
    """Anything with a ``name``."""

    name: str


T = TypeVar("T", bound=Named)


class Registry(dict[str, T]):
    """Objects by name, each registered once.

    Parameters
    ----------
    what : str
        What the objects are, for the message on a second registration ("limit kind").
    field : str
        The input field that names one, for the message on an unknown name ("limit", "form").
    """

    def __init__(self, what: str, field: str) -> None:
        super().__init__()
        self.what, self.field = what, field

    def register(self, item: T) -> T:
        """Register ``item`` under its name and return it (ValueError if the name is taken)."""
        if item.name in self:
            raise ValueError(f"{self.what}: {item.name!r} is registered already")
        self[item.name] = item
        return item

    def lookup(self, name: str) -> T:
        """The object called ``name`` (KeyError listing the registered names otherwise)."""
        try:
            return self[name]
        except KeyError:
            raise KeyError(
                f"{self.field}: got {name!r}, expected one of {', '.join(self)}"
            ) from None


__all__ = ["Named", "Registry"]
