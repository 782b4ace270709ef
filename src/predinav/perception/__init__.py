"""Cue detection from per-ray ranges (and colours): shared by the simulator and real sensors."""
