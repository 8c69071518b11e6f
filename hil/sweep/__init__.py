"""`hil sweep`: the spec, its points run in batches, the local and Ray engines,
the report."""
