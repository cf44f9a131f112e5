# Ingest source "simulator": run the built-in simulator on a preset, live.
preset: set1
exit_when_done: false
