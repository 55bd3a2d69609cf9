"""AC dipole allocation (:mod:`allocation`) on the plant's dipole model; FMU adapter in
:mod:`dipole_allocator_fmu`."""
