"""skysentry.evaluate stage."""
