"""skysentry.scenes stage."""
