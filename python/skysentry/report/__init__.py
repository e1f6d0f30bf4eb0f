"""skysentry.report stage."""
