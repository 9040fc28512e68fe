"""Tracks, the racing velocity profile and the `racing` planner (a reference source).

Importing this package registers `reference: {type: racing}`.
"""
from testbench.planner.laps import track_metrics
from testbench.planner.profile import Profile, VelocityProfile
from testbench.planner.racing import RacingPlanner, RacingSettings
from testbench.planner.track import Track

__all__ = ["Profile", "RacingPlanner", "RacingSettings", "Track", "VelocityProfile", "track_metrics"]
