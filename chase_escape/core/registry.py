"""Name -> policy factory registries, one per role (chasers, escapees), with entry points.

A name resolves to, in order of precedence: a built-in (which nothing can shadow), one registered
at run time with ``register``, or another installed package's entry point in the role's group
(``chase_escape.chasers`` / ``chase_escape.escapees``). A factory is a callable
(``factory(**kwargs) -> policy``) or a ``"module:attr"`` string, imported only when first used.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from importlib import metadata
from typing import Any, Union

Factory = Union[Callable[..., Any], str]


class Registry:
    """The names of one role's policies (see the module docstring)."""

    def __init__(self, role: str, entry_point_group: str, builtins: dict[str, Callable[..., Any]]) -> None:
        self.role, self.group, self.builtins = role, entry_point_group, builtins
        self._registered: dict[str, Factory] = {}
        self._warned: set[str] = set()

    def register(self, name: str, factory: Factory | None = None, *, overwrite: bool = False):
        """Register ``factory`` under ``name``; without ``factory``, return a decorator that does.

        Raises:
            ValueError: ``name`` is built in, taken (pass ``overwrite=True``) or malformed.
        """
        if not isinstance(name, str) or not name or ":" in name:
            raise ValueError(f"{self.role} name: expected a non-empty string without ':', got {name!r}")

        def _register(f: Factory):
            if name in self.builtins:
                raise ValueError(f"{self.role} {name!r} is built in; register yours under another name")
            if not overwrite and name in self.known():
                raise ValueError(f"{self.role} {name!r} is already registered; pass overwrite=True to replace it")
            if not (callable(f) or (isinstance(f, str) and ":" in f)):
                raise TypeError(f"{self.role} {name!r}: expected a callable or a 'module:attr' string, got {f!r}")
            self._registered[name] = f
            return f

        return _register if factory is None else _register(factory)

    def unregister(self, name: str) -> None:
        """Forget a name registered with :meth:`register` (built-ins stay)."""
        if name in self.builtins:
            raise ValueError(f"{self.role} {name!r} is built in and cannot be unregistered")
        self._registered.pop(name, None)

    def names(self) -> list[str]:
        return sorted(self.known())

    def known(self) -> dict[str, Factory]:
        found: dict[str, Factory] = {}
        try:
            eps = metadata.entry_points(group=self.group)
        except TypeError:  # Python 3.9's entry_points() takes no group; it returns a dict of lists, which
            # the stubs mypy checks against (python_version 3.11) type as the deprecated EntryPoints shim
            eps = metadata.entry_points().get(self.group, [])  # type: ignore[arg-type]
        for ep in eps:
            if ep.name in self.builtins:
                self._warn_once(f"entry point {ep.name} = {ep.value} in {self.group!r} reuses a built-in "
                                f"{self.role} name and is ignored; rename it in its package")  # fmt: skip
                continue
            found[ep.name] = ep.value
        found.update(self._registered)
        found.update(self.builtins)
        return found

    def factory(self, name: str, extra: str = "") -> Callable[..., Any]:
        """The factory of ``name``; an unknown name is a ``ValueError`` listing the known ones."""
        known = self.known()
        if name not in known:
            raise ValueError(f"unknown {self.role} {name!r}; known: {sorted(known)}{extra}")
        f = known[name]
        return _load_attr(f) if isinstance(f, str) else f

    def _warn_once(self, message: str) -> None:
        if message not in self._warned:
            self._warned.add(message)
            warnings.warn(message, stacklevel=4)


def _load_attr(target: str) -> Callable[..., Any]:
    module, _, attr = target.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj
