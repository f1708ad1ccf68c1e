"""The Elaia GCS application: CLI, execution controller, monitor, journal, console."""
