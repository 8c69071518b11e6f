"""`hil calibrate`: a robot profile's physical fields fitted to logs of a real robot."""
