"""The conveyor model: physics built from a scenario (masses, drives, take-ups, running resistance)."""
