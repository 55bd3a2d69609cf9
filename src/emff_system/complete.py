"""``python -m emff_system complete FMU [-o OUT]``: complete a user's FMU (e.g. one made with
pythonfmu 0.7) so that it passes ``fmpy validate``, with what the project's own FMUs get from
:mod:`fmi_adapter.variables`:

* units: a Real variable without one whose name and number of indices match a term of the
  controller contract (:mod:`emff_system.contract`; ``r[2,1]`` → ``m``), as an input or output for
  a signal and as a parameter for a parameter, gets the contract's unit, and every unit used gets
  its ``<UnitDefinitions>`` entry;
* variability: a parameter without one becomes ``fixed``, an Integer or Boolean input, output or
  local without one ``discrete`` (FMI 2.0 has no continuous parameters, Integers or Booleans);
* ``<ModelStructure>``: every output in ``<Outputs>`` (its declared dependencies kept, else none
  declared, i.e. it may depend on all inputs) and, unless its ``initial`` is ``exact``, in
  ``<InitialUnknowns>``.

Names, causalities and values are never changed. Prints each change; rewrites the FMU in place
unless given OUT.
"""
from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy.validation import validate_fmu

from cosim.errors import MasterError
from fmi_adapter.variables import UNITS, add_units, write_model_structure
from modelbase.names import parse_name

from .contract import ROLE, contract

MODEL_DESCRIPTION = "modelDescription.xml"


def _read(fmu: Path) -> ET.Element:
    if not fmu.is_file():
        raise MasterError(f"{fmu}: no such FMU")
    try:
        with zipfile.ZipFile(fmu) as archive:
            return ET.fromstring(archive.read(MODEL_DESCRIPTION))
    except (zipfile.BadZipFile, KeyError, ET.ParseError) as exc:
        raise MasterError(f"{fmu}: not an FMU with a readable {MODEL_DESCRIPTION} ({exc})") from None


def contract_units(root: ET.Element) -> dict[str, str]:
    """Variable name → unit for the Real variables without a unit that match a contract term (see
    the module docstring), and for those whose unit is one of :data:`~fmi_adapter.variables.UNITS`
    but not defined."""
    terms = contract(ROLE)
    defined = {u.get("name") for u in root.findall("UnitDefinitions/Unit")}
    units = {}
    for sv in root.findall("ModelVariables/ScalarVariable"):
        real, name = sv.find("Real"), sv.get("name")
        if real is None:
            continue
        if real.get("unit") is None:
            term = _matching_term(terms, name, sv.get("causality"))
            if term is not None and term.unit:
                units[name] = term.unit
        elif real.get("unit") in UNITS and real.get("unit") not in defined:
            units[name] = real.get("unit")
    return units


def _matching_term(terms: dict, name: str, causality: str | None):
    """The contract term of the variable ``name``: same base name and number of indices, a signal
    (input or output) for a signal, a parameter for a parameter; else None."""
    base, index = parse_name(name)
    term = terms.get(base)
    if term is None or len(term.shape) != len(index):
        return None
    signals = {"input", "output"}
    return term if term.kind == causality or (term.kind in signals and causality in signals) else None


def explicit_variability(root: ET.Element) -> list[str]:
    """Set the variability FMI 2.0 requires where the default (continuous) is illegal; returns the
    variables changed."""
    changed = []
    for sv in root.findall("ModelVariables/ScalarVariable"):
        if sv.get("variability") is not None:
            continue
        causality = sv.get("causality", "local")
        if causality == "parameter":
            sv.set("variability", "fixed")
        elif sv.find("Real") is None and causality in ("input", "output", "local"):
            sv.set("variability", "discrete")
        else:
            continue
        changed.append(sv.get("name"))
    return changed


def output_dependencies(root: ET.Element) -> dict[str, list[str] | None]:
    """Every output with the dependencies its ``<Outputs>`` entry declares (names), else None."""
    variables = root.findall("ModelVariables/ScalarVariable")
    declared = {}
    for unknown in root.findall("ModelStructure/Outputs/Unknown"):
        deps = unknown.get("dependencies")
        declared[int(unknown.get("index"))] = (None if deps is None else
                                               [variables[int(i) - 1].get("name") for i in deps.split()])
    return {sv.get("name"): declared.get(i) for i, sv in enumerate(variables, start=1)
            if sv.get("causality") == "output"}


def complete_fmu(fmu: Path, out: Path | None = None) -> Path:
    """Complete ``fmu`` (see the module docstring) into ``out`` (default: in place); print what
    changed. Raises :class:`MasterError` if it still fails ``fmpy validate``."""
    fmu = Path(fmu)
    out = Path(out) if out is not None else fmu
    root = _read(fmu)
    ET.indent(root, space="\t")
    structure = _structure(root)
    units = contract_units(root)
    unit_names = add_units(root, units)
    variability = explicit_variability(root)
    outputs = output_dependencies(root)
    write_model_structure(root, outputs)
    ET.indent(root, space="\t")
    changes = []
    if unit_names:
        changes.append(f"units on {len(unit_names)} variables ({', '.join(sorted(set(units.values())))})")
    if variability:
        changes.append(f"explicit variability on {len(variability)} variables ({_names(variability)})")
    if _structure(root) != structure:
        changes.append(f"ModelStructure: {len(outputs)} outputs, "
                       f"{len(root.findall('ModelStructure/InitialUnknowns/Unknown'))} initial unknowns")
    _write(fmu, out, ET.tostring(root, xml_declaration=True, encoding="UTF-8") if changes else None)
    print(f"{out}: " + ("; ".join(changes) if changes else "nothing to complete"))
    problems = validate_fmu(str(out))
    if problems:
        raise MasterError(f"{out} still fails fmpy validate: " + " ".join(p.strip() for p in problems))
    return out


def _structure(root: ET.Element) -> bytes:
    structure = root.find("ModelStructure")
    return b"" if structure is None else ET.tostring(structure)


def _names(names: list[str]) -> str:
    return ", ".join(names[:5]) + (f", … ({len(names) - 5} more)" if len(names) > 5 else "")


def _write(fmu: Path, out: Path, xml: bytes | None) -> None:
    """``fmu`` with ``xml`` as its model description (unchanged if None) written to ``out``,
    replaced whole."""
    with tempfile.NamedTemporaryFile(dir=out.parent, prefix=out.name, suffix=".partial", delete=False) as tmp:
        partial = Path(tmp.name)
    try:
        if xml is None:
            shutil.copyfile(fmu, partial)
        else:
            with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as target:
                for item in source.infolist():
                    data = xml if item.filename == MODEL_DESCRIPTION else source.read(item)
                    target.writestr(item, data)
        partial.replace(out)
    finally:
        partial.unlink(missing_ok=True)
