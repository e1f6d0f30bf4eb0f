"""skysentry.imageparams stage."""
