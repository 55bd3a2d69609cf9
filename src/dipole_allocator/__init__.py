"""AC dipole allocation (:mod:`allocation`) on the plant's dipole model; FMU adapter in
:mod:`emff_fmus.dipole_allocator_fmu`."""
