"""grandata.measures."""
