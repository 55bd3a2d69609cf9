"""Run an SSP in OSP libcosim (PyPI ``libcosimpy``) and print the plant's final outputs as JSON.

    python tests/libcosim_run.py <system.ssp> <stop time s> [step s]

libcosim reads our SSP archives as built (flat system, one ParameterBinding per component, the
default scenario's ``.ssv``); its fixed-step algorithm steps all FMUs from the values of the
previous step (Jacobi), like our master with ``jacobi=True``.
"""
from __future__ import annotations

import json
import sys

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy._internal import get_last_error_message

NS = 1_000_000_000   # libcosim's time unit


def main(ssp: str, stop_time: float, step: float = 0.1) -> int:
    log_output_level(CosimLogLevel.WARNING)
    try:
        execution = CosimExecution.from_ssp_file(ssp, step_size=int(round(step * NS)))
    except AssertionError:
        print(f"libcosim could not load {ssp}: {get_last_error_message()}", file=sys.stderr)
        return 1
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    references = {v.name.decode(): v.reference for v in execution.slave_variables(index["plant"])}
    if not execution.simulate_until(int(round(stop_time * NS))):
        print(f"libcosim stopped: {get_last_error_message()}", file=sys.stderr)
        return 1
    names = sorted(name for name in references if name.split("[")[0] in ("r", "v", "sigma", "omega", "h", "L"))
    values = observer.last_real_values(index["plant"], [references[name] for name in names])
    print(json.dumps(dict(zip(names, values))))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], float(sys.argv[2]), *(float(a) for a in sys.argv[3:4])))
