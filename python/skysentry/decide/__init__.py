"""skysentry.decide stage."""
