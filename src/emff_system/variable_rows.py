"""The variables of a model description as table rows, arrays collapsed: elements ``r[1,1]`` …
``r[5,3]`` become one row ``r[j,k]`` with its shape and the description of the first element,
the parts that follow the indices generalised ("satellite 1" → "satellite j", "B_1" → "B_j",
"x" → "component k"). The docs' tables (:mod:`emff_system.docs`) and the controller contract
(:mod:`emff_system.contract`) are made of them."""
from __future__ import annotations

import difflib
import os
import re
from dataclasses import dataclass

from modelbase.names import element_name, parse_name

CAUSALITY_ORDER = ("input", "output", "parameter", "calculatedParameter", "local", "independent")
COMPONENTS = ("x", "y", "z")
_TOKEN = re.compile(r"\w+|\s+|[^\w\s]")


@dataclass(frozen=True)
class Row:
    """One variable, or one array of variables, of a model description."""
    base: str            # the variable's or the array's name, e.g. "r"
    letters: tuple[str, ...]   # an array's index names, e.g. ("j", "k"); () for a scalar
    shape: str           # e.g. "5×3"; "" for a scalar
    causality: str
    variability: str
    type: str            # Real, Integer, Boolean, String
    unit: str
    start: str           # "" without start value, "…" when the elements' start values differ
    description: str

    @property
    def name(self) -> str:
        """The row's label, e.g. ``r[j,k]``."""
        return element_name(self.base, self.letters)


def _letters(ndim: int, numeric: bool) -> tuple[str, ...]:
    """Index names: satellites j, then components k, l (a single index is j only if it counts
    satellites)."""
    return ("j", "k", "l")[:ndim] if ndim > 1 else (("j",) if numeric else ("k",))


def _replacement(first: str, other: str, letter: str) -> str:
    """``first`` with the part that differs from ``other`` named by ``letter`` ("B_1" → "B_j",
    "x" → "component k")."""
    prefix = os.path.commonprefix([first, other])
    suffix = os.path.commonprefix([first[len(prefix):][::-1], other[len(prefix):][::-1]])[::-1]
    middle = first[len(prefix):len(first) - len(suffix)]
    word = f"component {letter}" if middle in COMPONENTS and not prefix and not suffix else letter
    return prefix + word + suffix


def generalise(descriptions: dict[tuple[int, ...], str]) -> tuple[str, tuple[str, ...]]:
    """The description of an array's first element with the index-dependent parts named, and the
    index names; ``descriptions`` maps 1-based index tuples to the elements' descriptions."""
    first_index = min(descriptions)
    tokens = _TOKEN.findall(descriptions[first_index])
    ndim = len(first_index)
    names: dict[int, tuple[int, str]] = {}   # token position -> (axis, replacement)
    numeric = False
    for axis in range(ndim):
        neighbour = first_index[:axis] + (first_index[axis] + 1,) + first_index[axis + 1:]
        if neighbour not in descriptions:
            continue
        other = _TOKEN.findall(descriptions[neighbour])
        for op, i1, i2, j1, j2 in difflib.SequenceMatcher(a=tokens, b=other, autojunk=False).get_opcodes():
            if op == "replace" and i2 - i1 == j2 - j1:
                for i, j in zip(range(i1, i2), range(j1, j2)):
                    names[i] = (axis, other[j])
                    numeric |= ndim == 1 and tokens[i].isdigit()
    letters = _letters(ndim, numeric)
    for i, (axis, other) in names.items():
        tokens[i] = _replacement(tokens[i], other, letters[axis])
    text = re.sub(r",\s*(?=,)", "", "".join(tokens))   # an empty component label: "momentum, , frame I"
    return text, letters


def _start(values: list) -> str:
    """The start value shared by all elements ("" for none, "…" when they differ)."""
    if all(v is None for v in values):
        return ""
    if len(set(values)) > 1:
        return "…"
    try:
        return f"{float(values[0]):.10g}"
    except (TypeError, ValueError):   # "true", "false", strings
        return str(values[0])


def variable_rows(model_description) -> list[Row]:
    """The rows of an ``fmpy`` model description, arrays collapsed, ordered by causality."""
    groups: dict[str, list] = {}
    for variable in model_description.modelVariables:
        groups.setdefault(parse_name(variable.name)[0], []).append(variable)
    rows = []
    for base, variables in groups.items():
        first = variables[0]
        if len(variables) == 1 and not parse_name(first.name)[1]:
            letters, shape, description = (), "", first.description or ""
        else:
            index = {parse_name(v.name)[1]: v.description or "" for v in variables}
            description, letters = generalise(index)
            shape = "×".join(str(max(i[axis] for i in index)) for axis in range(len(letters)))
        rows.append(Row(base, letters, shape, first.causality, first.variability, first.type, first.unit or "",
                        _start([v.start for v in variables]), description))
    order = {c: i for i, c in enumerate(CAUSALITY_ORDER)}
    return sorted(rows, key=lambda r: order.get(r.causality, len(order)))
