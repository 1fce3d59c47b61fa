"""grandata.models."""
