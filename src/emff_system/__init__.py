"""The EMFF system: the systems and scenarios as data, SSP archives, the Gauss-Seidel master, the
in-process reference loop, whole-system FMUs, metrics and plots."""
