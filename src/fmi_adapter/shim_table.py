"""The variable table the C shim checks every FMI call against (``resources/emff_variables.tsv``).

``build.py`` writes it into every FMU from the FMU's final model description; ``fmi2_shim.c``
reads it at ``fmi2Instantiate`` to refuse unknown value references, wrong types, writes to outputs
and parameter writes outside the modes their variability allows (docs/runtime.md, "What the shim
refuses") before a call reaches pythonfmu.

Format: one line per variable, tab-separated ``vr type causality variability name``, e.g.
``17	Real	input	continuous	f_cmd[2,1]``; the FMI 2.0 defaults fill absent attributes
(causality ``local``, variability ``continuous``). Lines starting with ``#`` are comments, except
``# guid GUID``, the model description's GUID, which ``fmi2Instantiate`` checks.
"""
from __future__ import annotations

from xml.etree import ElementTree

FILE_NAME = "emff_variables.tsv"
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def variable_table(model_description: bytes) -> str:
    """The table's text for the model description XML ``model_description``."""
    root = ElementTree.fromstring(model_description)
    lines = [f"# guid {root.get('guid')}", "# vr\ttype\tcausality\tvariability\tname (read by fmi2_shim.c)"]
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        kind = next(child.tag for child in sv if child.tag in TYPES)
        name = sv.get("name")
        if any(c in name for c in "\t\n\r"):
            raise ValueError(f"variable name {name!r} holds a tab or line break")
        lines.append("\t".join((sv.get("valueReference"), kind, sv.get("causality", "local"),
                                sv.get("variability", "continuous"), name)))
    return "\n".join(lines) + "\n"
