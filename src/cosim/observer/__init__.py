"""What watches a run: recordings of named variables, progress on stderr."""
