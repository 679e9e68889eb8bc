"""The demo database manifest (data only)."""
