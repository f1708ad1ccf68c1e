"""Vehicle kinds, MAVLink mission items, mission files, and the MAVLink link."""
