"""phasemp."""
