"""A small typed name registry, one per concept: robots (:mod:`.robot`), controllers
(:mod:`.controllers`), action modes (:mod:`.actions`) and suites
(:mod:`.benchmark.suites`).

Each concept's module holds its built-in entries in a plain table of its own (e.g.
:data:`balance_env.controllers.CONTROLLERS`) and a :class:`Registry` over that table
for the entries added at run time (``register_controller``, ``register_suite``, ...).
The table is read live, not copied, so an entry added to it in the source is a built-in
like the others.  A registry refuses a name that is taken (:class:`DuplicateNameError`)
or that could not be written on a command line (:class:`RegistryNameError`), and an
unknown name is a :class:`~balance_env.errors.BalanceEnvValueError` that lists the known
names and ends in "did you mean ..." when one is close.  Registrations are undone with
``unregister_*`` (or :meth:`Registry.registered`, a context manager), so that a test
leaves none behind; built-in entries cannot be removed.

Registrations live in the process that made them: the benchmark's worker processes see
them when they are forked (Linux, the default there), not when they are spawned.
"""

from __future__ import annotations

import contextlib
import re
import threading
from collections.abc import Callable, Iterator, Mapping
from typing import Generic, TypeVar

from .errors import BalanceEnvTypeError, BalanceEnvValueError, did_you_mean

__all__ = ["Registry", "RegistryError", "DuplicateNameError", "RegistryNameError", "NAME_PATTERN"]

T = TypeVar("T")

#: What a registered name may be: a letter or digit, then letters, digits, ``_ . + -``
#: (no ``:``, which names a policy ``PREFIX:REST``, no ``,``, which separates the items
#: of a command-line list, no spaces).
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+\-]*")


class RegistryError(BalanceEnvValueError):
    """A registration refused (the message says why and what is allowed)."""


class DuplicateNameError(RegistryError):
    """A name that is registered already (built in, or registered earlier)."""


class RegistryNameError(RegistryError):
    """A name that cannot be registered (see :data:`NAME_PATTERN`, or reserved)."""


class Registry(Generic[T]):
    """Names -> entries of one kind: the built-in table ``builtin`` (read live) and the
    entries registered in this process, in that order.

    Args:
        kind: what an entry is, for messages (``"controller"``, ``"suite"``).
        builtin: the built-in entries (not copied: an entry added to the table is seen).
        check: called as ``check(name, entry)`` before an entry is registered; it raises
            to refuse it (e.g. a suite whose seed id another suite has).
        reserved: names that mean something else and cannot be registered.
        listing: the word before the list of names in an unknown-name message.
    """

    def __init__(self, kind: str, builtin: Mapping[str, T] | None = None,
                 check: Callable[[str, T], None] | None = None, reserved: tuple[str, ...] = (),
                 listing: str = "known"):
        self.kind = kind
        self._builtin: Mapping[str, T] = {} if builtin is None else builtin
        self._added: dict[str, T] = {}
        self._check = check
        self._reserved = tuple(reserved)
        self._listing = listing
        self._lock = threading.RLock()

    # ------------------------------------------------------------------ lookups
    def names(self) -> tuple[str, ...]:
        """Every name: the built-in ones, then those registered, in registration order."""
        with self._lock:
            return (*self._builtin, *(n for n in self._added if n not in self._builtin))

    def items(self) -> tuple[tuple[str, T], ...]:
        """``(name, entry)`` of every name, in :meth:`names` order."""
        with self._lock:
            return tuple((n, self._builtin[n] if n in self._builtin else self._added[n]) for n in self.names())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and (name in self._builtin or name in self._added)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def is_builtin(self, name: str) -> bool:
        """Whether ``name`` is one of the built-in table's."""
        return isinstance(name, str) and name in self._builtin

    def unknown(self, name: object, what: str | None = None) -> BalanceEnvValueError:
        """The error for an unknown ``name``: it names it and lists the known names, with
        "did you mean ..." when one is close (``what``: the noun, default :attr:`kind`)."""
        names = self.names()
        return BalanceEnvValueError(f"unknown {what or self.kind} {name!r}; {self._listing}: "
                                    f"{', '.join(names) or 'none'}{did_you_mean(name, names)}")

    def get(self, name: object) -> T:
        """The entry of ``name``; an unknown name is :meth:`unknown`'s error."""
        with self._lock:
            if isinstance(name, str):
                if name in self._builtin:
                    return self._builtin[name]
                if name in self._added:
                    return self._added[name]
            raise self.unknown(name)

    # ------------------------------------------------------------------ registration
    def register(self, name: str, entry: T) -> T:
        """Add ``entry`` under ``name`` (returned); a name that is taken is a
        :class:`DuplicateNameError`, a malformed or reserved one a
        :class:`RegistryNameError`, and what ``check`` refuses its own error."""
        if not isinstance(name, str):
            raise BalanceEnvTypeError(f"a {self.kind} name must be a string, got {type(name).__name__}")
        if not NAME_PATTERN.fullmatch(name):
            raise RegistryNameError(f"{self.kind} name {name!r} is not allowed: a letter or digit, then letters, "
                                    "digits, '_', '.', '+' or '-' (no ':', ',' or spaces)")
        if name in self._reserved:
            raise RegistryNameError(f"{self.kind} name {name!r} is reserved (it means something else: "
                                    f"{', '.join(self._reserved)}); choose another name")
        with self._lock:
            if name in self:
                where = "a built-in" if name in self._builtin else "already a registered"
                raise DuplicateNameError(f"{name!r} is {where} {self.kind}; choose another name (or "
                                         f"unregister the registered one first)")
            if self._check is not None:
                self._check(name, entry)
            self._added[name] = entry
        return entry

    def unregister(self, name: str) -> T:
        """Remove a registered entry (returned); a built-in one is a :class:`RegistryError`,
        an unknown one :meth:`unknown`'s error."""
        with self._lock:
            if isinstance(name, str) and name in self._builtin:
                raise RegistryError(f"{name!r} is a built-in {self.kind}: it cannot be unregistered")
            if not isinstance(name, str) or name not in self._added:
                raise self.unknown(name)
            return self._added.pop(name)

    @contextlib.contextmanager
    def registered(self, name: str, entry: T) -> Iterator[T]:
        """``with registry.registered(name, entry):`` the entry is registered inside the
        block only."""
        self.register(name, entry)
        try:
            yield entry
        finally:
            with self._lock:
                self._added.pop(name, None)
