"""grandata.sim."""
