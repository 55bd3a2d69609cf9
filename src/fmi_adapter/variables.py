"""Numpy-backed FMI variables for pythonfmu slaves, with units, frames and a complete ModelStructure.

pythonfmu 0.7 writes no units, no ``<InitialUnknowns>`` and no output dependencies, so its FMUs
fail ``fmpy validate``. :class:`VariableTable` registers structured-name variables (``r[2,1]`` is
component 1 of satellite 2, FMI 2.0 "structured" convention, 1-based) that read and write numpy
arrays in place, remembers each variable's unit, and completes the model description XML.
:meth:`VariableTable.parameters` registers the declared fields of a core parameter dataclass
(:mod:`modelbase.declared`) and builds the dataclass back from the values a host set.
"""
from __future__ import annotations

import math
from typing import Callable
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial

from modelbase.declared import declarations, default_for, shape_for
from modelbase.errors import check_finite
from modelbase.names import indexed_elements

AXES = "xyz"

# SI base-unit exponents of every unit the project uses (FMI 2.0 <BaseUnit>).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg.m/s": {"kg": 1, "m": 1, "s": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "A.m2": {"A": 1, "m": 2},
    "T": {"kg": 1, "s": -2, "A": -1},
    "1/s": {"s": -1},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
}

CAUSALITY = {
    "parameter": (Fmi2Causality.parameter, Fmi2Variability.fixed, Fmi2Initial.exact),
    "tunable": (Fmi2Causality.parameter, Fmi2Variability.tunable, Fmi2Initial.exact),
    "input": (Fmi2Causality.input, None, None),
    "output": (Fmi2Causality.output, None, None),
}


class VariableTable:
    """Registers variables on a slave and completes its model description.

    ``description`` may use ``{j}`` (1-based satellite), ``{axis}`` (x, y, z of the last index) and
    ``{k}``/``{l}`` (1-based second and third index).
    """

    def __init__(self, slave):
        self.slave = slave
        self.units: dict[str, str] = {}
        self.output_dependencies: dict[str, list[str]] = {}
        self.elements: dict[int, tuple[np.ndarray, int]] = {}   # value reference -> (array, flat index)
        self.inputs: list[tuple[str, np.ndarray]] = []            # input arrays, checked before each step
        self._input_views: list[np.ndarray] = []
        self._plans: dict[tuple, list | None] = {}

    def check_inputs(self) -> None:
        """Raise :class:`~modelbase.errors.ModelInputError` naming the first non-finite input
        element (``name[j,k]``, satellite j)."""
        views = self._input_views
        # x·0 is 0 for every finite x and NaN for ±inf and NaN: one dot product checks them all
        if not views or math.isfinite(np.concatenate(views, out=self._input_buffer) @ self._input_zeros):
            return
        for name, array in self.inputs:
            check_finite(name, array)

    def plan(self, vrs) -> list | None:
        """Runs ``(flat array view, start, stop)`` covering a list of value references in order
        (consecutive elements of one array form one run), or None if one is not an array element;
        cached, since masters ask for the same lists every step."""
        key = tuple(vrs)
        plan = self._plans.get(key, False)
        if plan is False:
            plan = []
            for vr in key:
                if vr not in self.elements:
                    plan = None
                    break
                array, flat = self.elements[vr]
                if plan and plan[-1][0] is array and plan[-1][3] == flat:
                    plan[-1][3] += 1
                else:
                    plan.append([array, array.reshape(-1), flat, flat + 1])
            self._plans[key] = plan = None if plan is None else [tuple(run[1:]) for run in plan]
        return plan

    def _register(self, cls, name, kind, unit, description, getter, setter, variability=None):
        causality, default_variability, initial = CAUSALITY[kind]
        if cls is not Real and default_variability is None:
            default_variability = Fmi2Variability.discrete  # FMI 2.0: no continuous Integer/Boolean
        var = cls(name, causality=causality, description=description, initial=initial,
                  variability=variability or default_variability, getter=getter,
                  setter=setter if kind != "output" else None)
        self.slave.register_variable(var)
        if unit is not None:
            if unit not in UNITS:
                raise KeyError(f"unit {unit!r} of {name} is not in fmi_adapter.variables.UNITS")
            self.units[name] = unit
        if kind == "output":
            self.output_dependencies[name] = []

    def array(self, name: str, array: np.ndarray, kind: str, unit: str, description: str) -> None:
        """Register every element of ``array`` (modified in place by the setters)."""
        if not array.flags.c_contiguous:
            raise ValueError(f"{name}: arrays behind FMI variables must be C-contiguous")
        for index, full in indexed_elements(name, array.shape):
            labels = {"j": index[0] + 1, "axis": AXES[index[-1]] if array.shape[-1] == 3 else ""}
            labels.update({key: index[pos] + 1 for key, pos in (("k", 1), ("l", 2)) if array.ndim > pos})
            self._register(Real, full, kind, unit, description.format(**labels),
                           getter=_element_getter(array, index), setter=_element_setter(array, index))
            self.elements[len(self.slave.vars) - 1] = (array, int(np.ravel_multi_index(index, array.shape)))
        if kind == "input":
            self.inputs.append((name, array))
            self._input_views.append(array.reshape(-1))
            size = sum(view.size for view in self._input_views)
            self._input_buffer, self._input_zeros = np.empty(size), np.zeros(size)

    def real(self, name: str, kind: str, unit: str, description: str) -> None:
        """Register the float attribute ``name`` of the slave."""
        self._register(Real, name, kind, unit, description, *_attribute_accessors(self.slave, name, float))

    def integer(self, name: str, kind: str, description: str) -> None:
        self._register(Integer, name, kind, None, description, *_attribute_accessors(self.slave, name, int))

    def boolean(self, name: str, kind: str, description: str) -> None:
        self._register(Boolean, name, kind, None, description, *_attribute_accessors(self.slave, name, bool))

    def parameters(self, cls, n: int, *, only=None, exclude=(), defaults=None) -> "DeclaredParameters":
        """Register every declared field of the dataclass ``cls`` as an FMI parameter, in declaration
        order, with its unit and description; the fields of a nested :func:`~modelbase.declared.group`
        take the group's place. Each value is an attribute of the slave of the field's name (an array
        of the declared shape for n satellites), starting at its declared default or ``defaults[name]``.

        ``only`` (top-level names) and ``exclude`` (names at any depth, left to the dataclass's
        default) select fields. Returns what builds ``cls`` back from the slave's values.
        """
        defaults = defaults or {}
        readers = {}
        for field in declarations(cls):
            name, metadata = field.name, field.metadata
            if (only is not None and name not in only) or name in exclude:
                continue
            if "group" in metadata:
                readers[name] = self.parameters(metadata["group"], n, exclude=exclude, defaults=defaults).build
                continue
            value = defaults.get(name, default_for(field, n))
            unit, description = metadata["unit"], metadata["description"]
            if metadata["shape"]:
                setattr(self.slave, name, np.array(value, dtype=float).reshape(shape_for(field, n)))
                self.array(name, getattr(self.slave, name), "parameter", unit, description)
                readers[name] = _array_reader(self.slave, name)
                continue
            kind = field.type if isinstance(field.type, str) else field.type.__name__
            cast = {"float": float, "int": int, "bool": bool}[kind]
            setattr(self.slave, name, cast(value))
            if cast is float:
                self.real(name, "parameter", unit, description)
            else:
                (self.integer if cast is int else self.boolean)(name, "parameter", description)
            readers[name] = _attribute_accessors(self.slave, name, cast)[0]
        return DeclaredParameters(cls, readers)

    def complete_model_description(self, root: Element) -> Element:
        """Add units, ``<UnitDefinitions>`` and a full ``<ModelStructure>`` to pythonfmu's XML, and
        correct two attributes.

        Outputs are computed in ``doStep`` from the state only (no direct feedthrough), so every
        output has ``dependencies=""``; at initialisation they depend on the parameters.

        ``description`` is the instance's if set, else the class's (pythonfmu prefers the class
        attribute; the scenario FMUs set their instance's from the build configuration).
        ``needsExecutionTool`` is false: in FMI 2.0 it means that the FMU only holds the
        communication with a tool that executes the model; these FMUs hold their model (the Python
        sources in resources/) and execute it in the host process, in a Python interpreter their
        binary loads, a library dependency documented in the FMU (documentation/index.html,
        resources/requirements.txt).
        """
        root.set("description", self.slave.description or type(self.slave).description)
        root.find("CoSimulation").set("needsExecutionTool", "false")
        add_units(root, self.units)
        write_model_structure(root, self.output_dependencies)
        return root


def add_units(root: Element, units: dict[str, str]) -> list[str]:
    """Set ``unit`` on the ``<Real>`` of each variable ``units`` names (name → unit of :data:`UNITS`)
    and define every unit used that ``<UnitDefinitions>`` lacks (created after the
    ``<CoSimulation>``/``<ModelExchange>`` element when missing). Returns the variables changed."""
    changed = []
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        unit = units.get(sv.get("name"))
        if unit is not None:
            sv.find("Real").set("unit", unit)
            changed.append(sv.get("name"))
    defs = root.find("UnitDefinitions")
    defined = set() if defs is None else {u.get("name") for u in defs.findall("Unit")}
    new = sorted(set(units.values()) - defined)
    if new and defs is None:
        defs = Element("UnitDefinitions")
        kinds = [child for child in root if child.tag in ("ModelExchange", "CoSimulation")]
        root.insert(list(root).index(kinds[-1]) + 1, defs)
    for unit in new:
        SubElement(SubElement(defs, "Unit", name=unit), "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})
    return changed


def write_model_structure(root: Element, outputs: dict[str, list[str] | None]) -> None:
    """Replace ``<ModelStructure>`` by ``<Outputs>`` listing ``outputs`` (name → names of the variables
    it depends on; None: unknown, i.e. on all, no ``dependencies`` attribute) and
    ``<InitialUnknowns>`` listing those of them whose ``initial`` is not ``exact``."""
    variables = root.find("ModelVariables").findall("ScalarVariable")
    index_of = {sv.get("name"): i for i, sv in enumerate(variables, start=1)}
    initial = {sv.get("name"): sv.get("initial") for sv in variables}
    structure = root.find("ModelStructure")
    if structure is None:
        structure = SubElement(root, "ModelStructure")
    for child in list(structure):
        structure.remove(child)
    if not outputs:
        return
    listed = SubElement(structure, "Outputs")
    unknowns = SubElement(structure, "InitialUnknowns")
    for name, deps in outputs.items():
        attributes = {"index": str(index_of[name])}
        if deps is not None:
            attributes["dependencies"] = " ".join(str(index_of[d]) for d in deps)
        SubElement(listed, "Unknown", attributes)
        if initial[name] != "exact":
            SubElement(unknowns, "Unknown", index=str(index_of[name]))
    if not len(unknowns):
        structure.remove(unknowns)


class DeclaredParameters:
    """The FMI parameters :meth:`VariableTable.parameters` registered for a dataclass."""

    def __init__(self, cls, readers: dict[str, Callable]):
        self.cls, self.readers = cls, readers

    def values(self) -> dict:
        """The registered fields' current values (arrays copied, nested groups built)."""
        return {name: read() for name, read in self.readers.items()}

    def build(self, **given):
        """``cls`` from the current values and ``given`` further fields (not validated)."""
        return self.cls(**self.values(), **given)


def _array_reader(owner, name: str) -> Callable[[], np.ndarray]:
    return lambda: getattr(owner, name).copy()


def _element_getter(array: np.ndarray, index: tuple[int, ...]) -> Callable[[], float]:
    return lambda: float(array[index])


def _element_setter(array: np.ndarray, index: tuple[int, ...]) -> Callable[[float], None]:
    def setter(value):
        array[index] = value
    return setter


def _attribute_accessors(owner, name: str, cast):
    def getter():
        return cast(getattr(owner, name))

    def setter(value):
        setattr(owner, name, cast(value))
    return getter, setter
