"""SSP 1.0 archives for the master: the reader (:mod:`.read`), the writer (:mod:`.write`) and the
names both use (:mod:`.names`)."""
