"""Structured variable names, the one grammar of the project's FMI arrays.

An array element is named ``base[i,j,…]`` with 1-based indices (FMI 2.0's structured naming
convention, ``variableNamingConvention="structured"``): ``r[2,3]`` is element (2, 3) of ``r``,
``inertia[1,2,2]`` element (1, 2, 2) of ``inertia``. Any other name is a scalar named by itself
(``mass``, but also ``a[x]`` or ``a[1][2]``, which are not elements of this grammar). A run of
consecutive elements of one array is written first..last: ``mu_dc[1,1]..[5,3]``.
"""
from __future__ import annotations

import itertools
import re
from typing import Iterable, Iterator, Sequence

ELEMENT = re.compile(r"(?P<base>[^\[\]]+)\[(?P<index>\d+(?:,\d+)*)\]")


def parse_name(name: str) -> tuple[str, tuple[int, ...]]:
    """``"r[2,3]"`` → ``("r", (2, 3))`` (1-based indices); a scalar ``"mass"`` → ``("mass", ())``."""
    match = ELEMENT.fullmatch(name)
    if match is None:
        return name, ()
    return match["base"], tuple(int(i) for i in match["index"].split(","))


def base_name(name: str) -> str:
    """The array a name is an element of (``"r[2,3]"`` → ``"r"``), or the scalar's name."""
    return parse_name(name)[0]


def split_index(name: str) -> tuple[str, str]:
    """``"r[2,3]"`` → ``("r", "[2,3]")``; a scalar's index is ``""``."""
    match = ELEMENT.fullmatch(name)
    return (name, "") if match is None else (match["base"], name[len(match["base"]):])


def element_name(base: str, index: Sequence[int | str] = ()) -> str:
    """``("r", (2, 3))`` → ``"r[2,3]"`` (1-based); an empty index gives the scalar ``base``. Index
    names (``("r", ("j", "k"))`` → ``"r[j,k]"``) label a whole array in tables."""
    return f"{base}[{','.join(map(str, index))}]" if len(index) else base


def element_names(base: str, shape: Sequence[int]) -> list[str]:
    """The names of every element of an array of ``shape``, in FMI order (last index fastest);
    a scalar (shape ``()``) is ``[base]``."""
    return [element_name(base, index) for index in itertools.product(*(range(1, n + 1) for n in shape))]


def indexed_elements(base: str, shape: Sequence[int]) -> Iterator[tuple[tuple[int, ...], str]]:
    """(0-based index, name) of every element of an array of ``shape``, in FMI order:
    ``("r", (5, 3))`` yields ``((0, 0), "r[1,1]")``, ``((0, 1), "r[1,2]")``, …"""
    for index in itertools.product(*(range(n) for n in shape)):
        yield index, element_name(base, [i + 1 for i in index])


def is_element(name: str, of: str) -> bool:
    """Whether ``name`` is an element ``of[…]`` of the array ``of``."""
    match = ELEMENT.fullmatch(name)
    return match is not None and match["base"] == of


def span(names: Sequence[str]) -> str:
    """Elements of one array as ``r[1,1]..[5,3]`` (first..last), a single name as itself."""
    if len(names) == 1:
        return names[0]
    array, first = split_index(names[0])
    return f"{array}{first}..{split_index(names[-1])[1]}"


def runs(names: Sequence[str], chosen: Iterable[str]) -> list[str]:
    """The ``chosen`` of ``names`` (in ``names``' order, e.g. a model description's) as
    :func:`span` s of consecutive elements of one array: ``mu_dc[1,1]..[5,3]``."""
    picked, spans, run = set(chosen), [], []
    for name in [*names, None]:
        if name in picked and (not run or base_name(name) == base_name(run[-1])):
            run.append(name)
            continue
        if run:
            spans.append(span(run))
        run = [name] if name in picked else []
    return spans
