"""Conveyor configs shipped with beltlab."""
