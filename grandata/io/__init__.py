"""grandata.io."""
