"""grandata.events."""
