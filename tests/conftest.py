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

# The files that compile nothing, run first on the other worker while one compiles the stepper
# (pytest-xdist hands out files in collection order): see ``pytest_collection_modifyitems``.
FIRST = "test_compiled.py"
LIGHT = ("test_layers.py", "test_codegen.py", "test_table.py", "test_profiles.py", "test_docs.py",
         "test_doc_links.py", "test_docs_site.py")


def pytest_collection_modifyitems(config, items):
    """test_compiled.py first, then the files that compile nothing, then the rest in their order:
    on an empty cache one worker compiles the stepper while the other runs those."""
    def rank(item):
        name = item.path.name
        return 0 if name == FIRST else 1 if name in LIGHT else 2
    items.sort(key=rank)  # (stable: each file's tests keep their order)


@pytest.fixture(scope="session", autouse=True)
def _one_compile_at_a_time():
    """The compiled stepper's entry compiled (or loaded from numba's cache) by one test process
    at a time, under a file lock: a worker that needs it while another compiles it waits, then
    loads it from the cache, instead of compiling it too on the same two cores.  (It changes no
    result: every test runs its own steps.)"""
    import fcntl
    import tempfile
    from pathlib import Path

    from beltlab.integrators import first_class

    entry, path = first_class.entry, Path(tempfile.gettempdir()) / "beltlab-tests-compile.lock"

    def locked(dispatcher, args):
        with open(path, "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                return entry(dispatcher, args)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)
    first_class.entry = locked
    yield
    first_class.entry = entry


DEFAULTS = dict(length=500.0, elements=20, eta=1.0e6, load=60.0, carry_res="friction = 0.025",
                return_res="friction = 0.025", start_time=10.0, profile="harrison",
                takeup='kind = "gravity"\nmass = 8000.0\nposition = 50.0', dt=0.01, t_end=20.0,
                output_interval=0.1)


@pytest.fixture(autouse=True)
def registries_restored():
    """Every registry as it was before the test: a test that registers (or removes) a law, an
    integrator, an observable, a drive kind or a take-up kind leaves nothing behind."""
    from beltlab import integrators
    from beltlab.experiments.runs import observables
    from beltlab.experiments.scenario import drive_kinds, takeups
    from beltlab.rheology import LAWS

    plain = [(registry, dict(registry)) for registry in (LAWS, integrators.REGISTRY, observables.SAMPLED)]
    unions = [(kinds, dict(kinds.classes)) for kinds in (drive_kinds.DRIVE, takeups.TAKEUP)]
    yield
    for registry, saved in plain:
        if registry != saved:
            registry.clear()
            registry.update(saved)
    for kinds, saved in unions:
        if kinds.classes != saved:
            kinds.restore(saved)


def small_config(**changes) -> str:
    return SMALL.format(**{**DEFAULTS, **changes})


@pytest.fixture
def write_config(tmp_path):
    def write(text=None, name="case.toml", **changes):
        path = tmp_path / name
        path.write_text(small_config(**changes) if text is None else text)
        return path
    return write
