"""A pure-Python MAVLink vehicle simulator (imports none of gcs, missions, vehicles)."""
