"""The 2DRobot study: what blocks learning in the stored actors (diagnose.py: joint limits,
tanh saturation, success) and which seeds of a preset learn and what they started from
(seeds.py)."""
