"""skysentry.detect stage."""
