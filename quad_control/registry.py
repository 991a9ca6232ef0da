"""One typed registry for every kind of plug-in: rate controllers, attitude laws, mixers,
attitude/altitude controllers and controller stacks.

A plug-in is one module in its kind's folder that registers a factory under a name, with the
table of its own options (:class:`quad_control.params.Param`, short names)::

    from quad_control.params import Param
    from quad_control.rate.base import RATE_CONTROLLERS

    @RATE_CONTROLLERS.register("my_pid", params=(
            Param("kp", "float_array", [0.3, 0.3, 0.2], "N m/(rad/s)", "P gain", lo=0.0,
                  length=3),), description="type: my_pid, my own rate PID.")
    class MyPID: ...

The node that loads the kind builds its parameter schema from the registered tables (the
options of ``my_pid`` are the node parameters ``my_pid.kp``, ...; :meth:`Registry.parameters`),
so the plug-in's file and its test are all a new plug-in needs. :meth:`Registry.options` reads
a plug-in's options from a node's flat parameters, :meth:`Registry.make` builds it and checks
the result against the kind's protocol (a ``runtime_checkable`` Protocol of
:mod:`quad_control.interfaces`): a plug-in that misses a method is refused at start-up.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Generic, TypeVar

from quad_control.params import Param, check_table
from quad_sim.validation import InputError

T = TypeVar("T")


@dataclass(frozen=True)
class Entry(Generic[T]):
    """One registered plug-in: its name, the factory that builds it, the table of its options
    (short names) and a one-line description (the comment above its options in the node's
    parameter file)."""

    name: str
    factory: Callable[..., T]
    params: tuple[Param, ...] = ()
    description: str = ""


class Registry(Generic[T]):
    """The plug-ins of one kind.

    ``kind`` names the kind in messages ("rate controller"), ``protocol`` is the interface
    every built object must satisfy, ``selector`` the parameter that names a plug-in
    (``rate_controller.type``), used in refusals."""

    def __init__(self, kind: str, protocol: type, selector: str) -> None:
        self.kind = kind
        self.protocol = protocol
        self.selector = selector
        self._entries: dict[str, Entry[T]] = {}

    def register(self, name: str, *, params: Sequence[Param] = (),
                 description: str = "") -> Callable[[Callable[..., T]], Callable[..., T]]:
        """Decorator: register the class or function it decorates under ``name``."""

        def deco(factory: Callable[..., T]) -> Callable[..., T]:
            if name in self._entries and self._entries[name].factory is not factory:
                raise ValueError(f"{self.kind} {name!r} is registered twice")
            self._entries[name] = Entry(name, factory, tuple(params), description)
            return factory

        return deco

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return sorted(self._entries)

    def entry(self, name: str) -> Entry[T]:
        """The entry of ``name``; InputError naming the selector and the allowed names."""
        try:
            return self._entries[name]
        except KeyError:
            raise InputError(f"{self.selector}: {name!r} unknown, allowed: "
                             f"{self.names()}") from None

    def make(self, name: str, *args, **kwargs) -> T:
        """``factory(*args, **kwargs)`` of ``name``, checked against the protocol."""
        obj = self.entry(name).factory(*args, **kwargs)
        if not isinstance(obj, self.protocol):
            raise TypeError(f"{self.kind} {name!r} does not satisfy "
                            f"{self.protocol.__name__}")
        return obj

    def options(self, name: str, flat: dict, where: str) -> dict:
        """The options of ``name`` (short names) read from flat parameters ``flat`` (keys
        ``<name>.<option>``; a missing one takes its default), checked by the plug-in's table;
        InputError naming ``<where>.<name>.<option>``."""
        prefix = name + "."
        given = {k[len(prefix):]: v for k, v in flat.items() if k.startswith(prefix)}
        return check_table(f"{where}.{name}", given, self.entry(name).params,
                           require_all=False)

    def parameters(self) -> tuple[Param, ...]:
        """Every plug-in's options as node parameters ``<name>.<option>``, in registration
        order."""
        return tuple(replace(p, name=f"{e.name}.{p.name}")
                     for e in self._entries.values() for p in e.params)

    def groups(self) -> dict[str, str]:
        """``{name: description}`` of the plug-ins with options (the comments above each
        group of options in the generated parameter file)."""
        return {e.name: e.description for e in self._entries.values() if e.params}


__all__ = ["Entry", "Registry"]
