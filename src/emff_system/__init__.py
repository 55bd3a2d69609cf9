"""The EMFF system: scenarios, SSP archives, the Gauss-Seidel master, whole-system FMUs, plots."""
