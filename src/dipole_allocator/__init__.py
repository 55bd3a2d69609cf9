"""AC dipole allocation on the plant's dipole model (FMU adapter: :mod:`emff_fmus.dipole_allocator_fmu`).

:mod:`.allocation` the public :class:`~.allocation.DipoleAllocator` and its warm-start memory;
:mod:`.settings` its user settings; :mod:`.objectives` the two objectives' strategies;
:mod:`.formulas` their formulas and :mod:`.kkt` the Newton-KKT iteration and the warm path
(compiled); :mod:`.newton` its Python front end and :mod:`.slsqp` the cold start; :mod:`.problem`
and :mod:`.scaling` one allocation and its scales; :mod:`.derivatives` the force and torque Jacobians and Hessian;
:mod:`.null_space` second-order checks.
"""
