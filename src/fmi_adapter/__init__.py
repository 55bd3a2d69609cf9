"""The generic FMI layer under the project's pythonfmu slaves: lifecycle and errors, variable
tables with units and a complete ModelStructure, build configuration, BLAS threads and the C shim.
It knows no EMFF variable; the EMFF adapters are in :mod:`emff_fmus`."""
