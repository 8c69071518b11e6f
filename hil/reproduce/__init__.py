"""`hil reproduce`: the paper's training and evaluation run again, its report and
its figures (Fig. 6, Table II)."""
