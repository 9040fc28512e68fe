"""Reference sources: manoeuvres from time signals (`signals`) and the racing planner on a track (`racing`,
with `track`, the velocity `profile` and the lap `laps` metrics)."""
