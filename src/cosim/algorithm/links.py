"""The links of a system: the connected Real outputs of each source (:class:`Outputs`, one
``fmi2GetReal`` each) and the connected Real inputs of each target (:class:`Inputs`, one
``fmi2SetReal`` each), copied between their ctypes buffers with ``memmove`` (no Python loop per
value). Calls go to the FMU's C functions directly, their arguments bound once (FMPy's wrappers
cost more than the transfer), and return the FMI status."""
from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np
from fmpy.fmi2 import fmi2Real, fmi2ValueReference

from ..errors import MasterError
from ..fmi.instance import Instance
from ..fmi.python_slave import PythonSlave


class Outputs:
    """The connected Real outputs of one source component (each variable once, however many
    inputs it feeds), read with one ``fmi2GetReal`` into :attr:`buffer`."""

    def __init__(self, source: Instance, vrs: list[int]):
        self.source = source
        self.position = {vr: i for i, vr in enumerate(vrs)}   # value reference -> index in the buffer
        self.vrs = (fmi2ValueReference * len(vrs))(*vrs)
        self.buffer = (fmi2Real * len(vrs))()
        self.pull: Callable[[], int] = _unbound

    def bind(self) -> None:
        """Bind the call to the instantiated component (after ``fmi2Instantiate``)."""
        slave = self.source.slave
        if isinstance(slave, PythonSlave):
            self.pull = partial(slave.get_into, list(self.vrs), np.frombuffer(self.buffer, dtype=float))
        else:
            self.pull = partial(self.source.function("fmi2GetReal"), slave.component, self.vrs, len(self.vrs),
                                self.buffer)


@dataclass
class Feed:
    """All Real connections from one source component to one target component: ``positions``
    index the source's :class:`Outputs` buffer, ``values`` is the feed's part of the target's
    :class:`Inputs` buffer (``target_vrs`` the inputs it sets)."""

    outputs: Outputs
    positions: list[int]
    target_vrs: ctypes.Array
    values: ctypes.Array | None = None
    copies: list[tuple[int, int, int]] | None = None   # memmove (to, from, bytes) of source runs into values

    @property
    def source(self) -> Instance:
        return self.outputs.source

    def fetch(self) -> None:
        """Copy the source's current outputs into :attr:`values` (none to copy if it is a view)."""
        for to, from_, size in self.copies:
            ctypes.memmove(to, from_, size)


class Inputs:
    """The connected Real inputs of one target component, set with one ``fmi2SetReal`` after
    each feed's values were copied from its source's :class:`Outputs` buffer. A target fed by
    one source whose values are one run of that buffer is set straight from it (no copy)."""

    def __init__(self, target: Instance, feeds: list[Feed]):
        self.target, self.feeds = target, feeds
        vrs = [vr for feed in feeds for vr in feed.target_vrs]
        self.vrs = (fmi2ValueReference * len(vrs))(*vrs)
        size = ctypes.sizeof(fmi2Real)
        first = feeds[0].positions[0]
        if len(feeds) == 1 and feeds[0].positions == list(range(first, first + len(vrs))):
            self.buffer = (fmi2Real * len(vrs)).from_buffer(feeds[0].outputs.buffer, first * size)
            feeds[0].values, feeds[0].copies = self.buffer, []
        else:
            self.buffer = (fmi2Real * len(vrs))()
            offset = 0
            for feed in feeds:
                feed.values = (fmi2Real * len(feed.positions)).from_buffer(self.buffer, offset * size)
                feed.copies = _runs_of(feed.positions, ctypes.addressof(feed.values),
                                       ctypes.addressof(feed.outputs.buffer), size)
                offset += len(feed.positions)
        self.copies = [copy for feed in self.feeds for copy in feed.copies]
        self.push: Callable[[], int] = _unbound

    def bind(self) -> None:
        """Bind the call to the instantiated component (after ``fmi2Instantiate``)."""
        self.push = _setter(self.target, self.vrs, self.buffer)

    def push_feed(self, feed: Feed) -> int:
        """Set one feed's inputs alone (at initialisation, where sources are set one by one)."""
        feed.fetch()
        return _setter(self.target, feed.target_vrs, feed.values)()


def _setter(target: Instance, vrs: ctypes.Array, values: ctypes.Array) -> Callable[[], int]:
    """The call setting ``vrs`` to ``values`` (``fmi2SetReal``), returning the FMI status."""
    slave = target.slave
    if isinstance(slave, PythonSlave):
        return partial(slave.set_from, list(vrs), np.frombuffer(values, dtype=float))
    return partial(target.function("fmi2SetReal"), slave.component, vrs, len(vrs), values)


def _runs_of(positions: list[int], to: int, from_: int, size: int) -> list[tuple[int, int, int]]:
    """memmove arguments copying buffer elements ``positions`` (from address ``from_``) to
    consecutive elements at address ``to``, one per run of consecutive positions; ``size`` bytes
    per element."""
    runs: list[list[int]] = []
    for i, position in enumerate(positions):
        if runs and position == runs[-1][1] + runs[-1][2]:
            runs[-1][2] += 1
        else:
            runs.append([i, position, 1])
    return [(to + i * size, from_ + position * size, count * size) for i, position, count in runs]


def _unbound() -> int:
    raise MasterError("the system is not instantiated: initialise it first")


def link(connections, components: dict[str, Instance]) -> tuple[dict[str, Outputs], dict[str, Inputs]]:
    """The :class:`Outputs` of every source and the :class:`Inputs` of every target of the (checked)
    ``connections``, by component name."""
    grouped: dict[tuple[str, str], list[tuple[int, int]]] = {}
    for c in connections:
        a, b = components[c.source].variables[c.output], components[c.target].variables[c.input]
        grouped.setdefault((c.source, c.target), []).append((a.valueReference, b.valueReference))
    outputs = {}
    for src in components:
        vrs = [pair[0] for (source, _), pairs in grouped.items() if source == src for pair in pairs]
        if vrs:
            outputs[src] = Outputs(components[src], list(dict.fromkeys(vrs)))
    inputs = {}
    for dst in components:
        feeds = [Feed(outputs[src], [outputs[src].position[p[0]] for p in pairs],
                      (fmi2ValueReference * len(pairs))(*[p[1] for p in pairs]))
                 for (src, target), pairs in grouped.items() if target == dst]
        if feeds:
            inputs[dst] = Inputs(components[dst], feeds)
    return outputs, inputs


Plan = list[tuple[Instance, list[Outputs], "Inputs | None"]]


def schedule(order: list[str], components: dict[str, Instance], outputs: dict[str, Outputs],
             inputs: dict[str, Inputs], jacobi: bool) -> Plan:
    """Per component in stepping ``order``: the sources to read before it steps (Gauss-Seidel: each
    source once after it stepped, when a later component needs it; Jacobi: none, all are read at
    the start of the step) and its inputs. The same at every step."""
    stale, plan = set(outputs), []
    for name in order:
        target = inputs.get(name)
        pulls = []
        for feed in target.feeds if target is not None and not jacobi else ():
            if feed.source.name in stale:
                pulls.append(feed.outputs)
                stale.discard(feed.source.name)
        plan.append((components[name], pulls, target))
        stale.add(name)
    return plan
