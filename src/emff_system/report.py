"""The end-of-run report of the command line: a run's figures (:func:`emff_system.metrics.summary`
plus the run's facts) as a small table with units, and the verdict against the scenario's
acceptance checks (:attr:`emff_system.scenarios.Scenario.acceptance`).

The checks are defined for the scenario's full length: a shorter run is not checked (the report
says which fraction of the scenario it covered). A failed allocation (the allocator held its last
dipoles) fails the run whatever the checks say.
"""
from __future__ import annotations

from dataclasses import dataclass

from .errors import EXIT_ERROR, EXIT_USAGE
from .scenarios import Check, Scenario
from .signals import EXIT_INTERRUPTED, EXIT_TERMINATED
from .systems import systems_running

EXIT_OK, EXIT_FAILED = 0, 3   # the run finished: every check that applies passed, or one failed
EXIT_STATUS = f"""exit status:
  {EXIT_OK:>3}  the run finished; every acceptance check that applies passed
  {EXIT_ERROR:>3}  error: a file could not be read, an FMU failed, ... (one line on stderr says what);
       the rows recorded until then are kept, summary.json says the result is incomplete
  {EXIT_USAGE:>3}  usage error: unknown option, scenario or SSP file; output folder already holds results
  {EXIT_FAILED:>3}  an acceptance check failed, or the allocator failed to allocate at some step
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C, SIGINT) between two steps; the rows so far are kept, incomplete
  {EXIT_TERMINATED}  terminated (SIGTERM), the same"""

# summary key → unit, in the JSON summary (SI; the table shows some in other units)
UNITS = {"stop_time": "s", "step_size": "s", "wall_time": "s", "orbits": "orbit", "max_L": "N m s",
         "final_L": "N m s", "wheel_spread_max": "1 (of max |L|)", "wheel_spread_final": "1 (of max |L|)",
         "position_error_max": "m", "position_error_final": "m", "sigma_max": "1", "sigma_final": "1",
         "mu_peak": "A m2", "allocator_failures": "steps", "steps": "steps"}

# label, summary key of the largest value, of the value at the end, unit shown, factor from SI
ROWS = (("position error, largest component", "position_error_max", "position_error_final", "mm", 1e3),
        ("|sigma|, largest MRP component", "sigma_max", "sigma_final", "-", 1.0),
        ("wheel-share deviation max_j |h_j - C L/m|", "wheel_spread_max", "wheel_spread_final", "% of max |L|", 1e2),
        ("|L|, frame I", "max_L", "final_L", "N m s", 1.0),
        ("peak dipole", "mu_peak", None, "A m^2", 1.0))


def _number(value: float) -> str:
    return f"{value:.4g}"


def table(summary: dict) -> str:
    """The run's figures: a row per quantity, its largest value and its value at the end, the unit."""
    rows = [("quantity", "max", "at end", "unit")]
    rows += [(label, _number(scale * summary[most]), _number(scale * summary[end]) if end else "", unit)
             for label, most, end, unit, scale in ROWS]
    rows += [("allocator failures", str(summary["allocator_failures"]), "", f"steps (of {summary['steps']})"),
             ("simulated time", f"{summary['stop_time']:.6g}", "", f"s ({_number(summary['orbits'])} orbits)"),
             ("wall time", f"{summary['wall_time']:.1f}", "", "s")]
    widths = [max(len(row[k]) for row in rows) for k in range(3)]
    return "\n".join(f"{a:<{widths[0]}}  {b:>{widths[1]}}  {c:>{widths[2]}}  {d}".rstrip() for a, b, c, d in rows)


@dataclass(frozen=True)
class Verdict:
    """The acceptance checks run (none when ``not_checked`` says why) and the allocator failures."""

    checks: tuple[Check, ...]
    not_checked: str
    allocator_failures: int

    @property
    def failed(self) -> bool:
        return self.allocator_failures > 0 or not all(ok for _, ok, _ in self.checks)

    @property
    def status(self) -> int:
        return EXIT_FAILED if self.failed else EXIT_OK

    def lines(self) -> list[str]:
        """A line per check, the allocator's line, then the result."""
        out = [f"{'PASS' if ok else 'FAIL'}  {name}  (measured {measured})" for name, ok, measured in self.checks]
        if self.not_checked:
            out.append(f"acceptance not checked: {self.not_checked}")
        if self.allocator_failures:
            out.append(f"FAIL  allocator: {self.allocator_failures} step(s) without an allocation (it held the "
                       f"last dipoles)")
        failed = sum(not ok for _, ok, _ in self.checks)
        passed = ("FAIL" if self.failed else "PASS" if self.checks else "OK (acceptance not checked)")
        counts = f"{len(self.checks) - failed} of {len(self.checks)} acceptance checks passed" if self.checks else ""
        allocator = (f"the allocator failed at {self.allocator_failures} step(s)" if self.allocator_failures
                     else "no allocator failure")
        out.append(f"result: {passed}" + "".join(f"; {part}" for part in (counts, allocator) if part))
        return out

    def as_json(self) -> dict:
        return {"result": "FAIL" if self.failed else "PASS" if self.checks else "not checked",
                "not_checked": self.not_checked or None,
                "acceptance": [{"check": name, "passed": ok, "measured": measured}
                               for name, ok, measured in self.checks]}


def coverage(case: Scenario, stop_time: float, step_size: float) -> str:
    """Why a run to ``stop_time`` (s) is too short for the acceptance of ``case``, or ""."""
    if stop_time >= case.stop_time - 0.5 * step_size:
        return ""
    return f"the run simulated {stop_time / case.stop_time * case.orbits:.3g} of the scenario's {case.orbits:g} orbits"


def verdict(case: Scenario, runs: dict[str, dict], stop_time: float, step_size: float) -> Verdict:
    """The checks of ``case`` on ``runs`` (``{system: {"run", "summary"}}``, each run ``stop_time`` s
    long with steps of ``step_size`` s)."""
    failures = sum(result["summary"]["allocator_failures"] for result in runs.values())
    short = coverage(case, stop_time, step_size)
    if short:
        return Verdict((), short, failures)
    checks = tuple(case.checks(runs))
    if checks:
        return Verdict(checks, "", failures)
    needed = systems_running(case.name)
    why = (f"the {case.name} checks compare {' and '.join(needed)}: run `python -m emff_system paper`"
           if set(runs) <= set(needed) else
           f"no acceptance check of {case.name} for {', '.join(runs)} (it has checks for {', '.join(needed)})")
    return Verdict((), why, failures)
