"""XML namespaces of SSP 1.0 and the project's annotation for its master."""
from __future__ import annotations

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
# <ssc:Annotation type=MASTER_ANNOTATION><Master stepSize order defaultScenario sharedParameters openInputs/>:
# the communication step (s), the Gauss-Seidel order and the shared parameters' base names
# (space-separated), the scenario the SSD binds, and the inputs meant to stay unconnected
# (space-separated component.base; optional)
MASTER_ANNOTATION = "org.emff-fmi.master"
SSD = "SystemStructure.ssd"   # the archive's system structure


def q(tag: str) -> str:
    """``"ssd:System"`` → ``"{namespace}System"`` (ElementTree's qualified name)."""
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"
