"""Loop closure after the run: a keyframe pose graph of scan registrations, optimised, and the map rebuilt."""
