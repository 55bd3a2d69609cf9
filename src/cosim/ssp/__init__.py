"""SSP 1.0 archives of the EMFF systems: the writer (:mod:`.write`, used by ``build.py``) and the
reader of the master (:mod:`.read`), with the names both use (:mod:`.names`)."""
