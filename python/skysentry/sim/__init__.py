"""skysentry.sim stage."""
