"""The EMFF system: the systems and scenarios as data, their SSP archives and role contracts for
the co-simulation core (:mod:`cosim`), the in-process reference loop, whole-system FMUs, metrics
and plots."""
