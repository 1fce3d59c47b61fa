"""grandata.report."""
