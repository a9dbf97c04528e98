"""Shared helpers: small conveyor configs written as TOML text."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

# Property tests: a fixed, derandomised profile in CI; HYPOTHESIS_PROFILE=long for a longer search.
settings.register_profile("ci", max_examples=25, derandomize=True, deadline=None)
settings.register_profile("long", max_examples=500, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

SMALL = """
[conveyor]
name = "small"
length = {length}
elements = {elements}

[belt]
law = "voigt"
mass = 40.0
breaking_strength = 2.0e6

[belt.parameters]
EA = 1.0e8
eta = {eta}

[carry]
idlers = 20.0
load = {load}
{carry_res}

[return]
idlers = 10.0
{return_res}

[drive]
speed = 4.0
start_time = {start_time}
profile = "{profile}"
inertia = 2000.0

[takeup]
{takeup}

[simulation]
dt = {dt}
t_end = {t_end}
output_interval = {output_interval}
"""

DEFAULTS = dict(length=500.0, elements=20, eta=1.0e6, load=60.0, carry_res="friction = 0.025",
                return_res="friction = 0.025", start_time=10.0, profile="harrison",
                takeup='kind = "gravity"\nmass = 8000.0\nposition = 50.0', dt=0.01, t_end=20.0,
                output_interval=0.1)


def small_config(**changes) -> str:
    return SMALL.format(**{**DEFAULTS, **changes})


@pytest.fixture
def write_config(tmp_path):
    def write(text=None, name="case.toml", **changes):
        path = tmp_path / name
        path.write_text(small_config(**changes) if text is None else text)
        return path
    return write
