"""The typed Scenario: immutable sections, drive and take-up kinds as classes, one-line errors."""

from typing import ClassVar, Literal

import numpy as np
import pytest
from conftest import small_config

from beltlab.experiments.errors import ConfigError
from beltlab.experiments.interface.api import simulate
from beltlab.experiments.scenario import config, drive_kinds, takeups
from beltlab.experiments.scenario.sections import PositiveOr

START = 'start_time = 10.0\nprofile = "harrison"'


def loaded(drive: str = START, **changes) -> config.Scenario:
    return config.loads(small_config(**changes).replace(START, drive))


def test_sections_refuse_assignment():
    cfg = loaded()
    with pytest.raises(TypeError, match=r"drive\.speed = 3\.0 .*replace\(\{'drive\.speed': 3\.0\}\)"):
        cfg.drive.speed = 3.0
    with pytest.raises(TypeError):
        cfg.belt.parameters["eta"] = 5e7  # would be silently ignored by the run
    assert cfg.replace({"belt.parameters.eta": 5e7}).law_object.values["eta"] == 5e7


@pytest.mark.parametrize("drive,kind", [
    (START, drive_kinds.VelocityDrive),
    ('mode = "coast"', drive_kinds.CoastDrive),
    ('mode = "torque"\nforce = [[0, 2e4], [5, 2e4]]', drive_kinds.TorqueDrive),
    (START + '\nmode = "controlled"\nkp = 1e5\nki = 1e4', drive_kinds.ControlledDrive),
    ('mode = "controlled"\nkp = 1e5\nki = 1e4\naction = "stop"\nstop_time = 5.0', drive_kinds.ControlledStop),
    (START + '\nmode = "coupling"\nnominal_force = 2e4\nslip = 0.04\nstart_factor = 1.2',
     drive_kinds.CouplingDrive),
])
def test_the_drive_table_is_one_kind(drive, kind):
    cfg = loaded(drive)
    assert type(cfg.drive) is kind
    assert cfg.drive.prescribed == (kind is drive_kinds.VelocityDrive)
    assert cfg.drive.stopping == (kind in (drive_kinds.CoastDrive, drive_kinds.ControlledStop))
    assert "inertia" not in type(cfg.drive).model_fields and cfg.drives[0].inertia == 2000.0


@pytest.mark.parametrize("takeup,kind", [
    ('kind = "gravity"\nmass = 8000.0\nposition = 50.0', takeups.Gravity),
    ('kind = "winch"\nmass = 800.0\nposition = 50.0\ntension = 4e4\nspeed = 0.5', takeups.Winch),
    ('kind = "hydraulic"\nmass = 800.0\nposition = 50.0\nband = [3e4, 5e4]', takeups.Hydraulic),
    ('kind = "fixed"\ntension = 4e4', takeups.Fixed),
])
def test_the_takeup_table_is_one_kind(takeup, kind):
    assert type(loaded(takeup=takeup).takeup) is kind


def test_a_key_of_another_kind_is_named_with_its_kinds():
    with pytest.raises(ConfigError, match=r"drive\.kp = 100000\.0: not for mode = 'velocity'; only for "
                                          r"mode = 'controlled'"):
        loaded(START + "\nkp = 1e5")
    with pytest.raises(ConfigError, match=r"takeup\.speed = 0\.5: not for kind = 'gravity'; only for "
                                          r"kind = 'winch'"):
        loaded(takeup='kind = "gravity"\nmass = 8000.0\nposition = 50.0\nspeed = 0.5')


def test_python_errors_name_the_arguments_not_the_command_line():
    """A value a Python caller gave is blamed on the arguments (the CLI prints the flag that
    passed it); a file's value that a change made invalid is blamed on the file."""
    from beltlab.experiments import compare, optimize_start
    from beltlab.experiments.errors import on_command_line
    from beltlab.experiments.model import equivalent

    cfg = loaded()
    calls = [lambda: cfg.replace({"drive.speed": -1.0}),
             lambda: config.loads(small_config(), overrides={"law": "zenr"}),
             lambda: config.loads(small_config(), overrides={"law": "zener"}),  # (the model's: loading)
             lambda: config.loads(small_config(), overrides={"dt": -1.0}),
             lambda: equivalent.convert(cfg, "voigtt"), lambda: optimize_start(cfg, -1.0),
             lambda: compare(cfg, laws=["voigtt"], integrators=["wilson"])]
    for call in calls:
        with pytest.raises(ConfigError) as e:
            call()
        assert str(e.value).startswith("arguments: "), str(e.value)
    assert on_command_line(ConfigError("arguments", "t_end", 0.0, "must be > 0")).key == "--t-end"
    with pytest.raises(ConfigError, match=r"^<string>: takeup\.position = 50\.0: must lie on the return"):
        cfg.replace({"conveyor.length": 40.0})
    with pytest.raises(ConfigError, match=r"^arguments: \[bogus\] = 1: unknown key"):
        cfg.replace({"bogus": 1})


class ConstantForce(drive_kinds.FreePulley, drive_kinds.Powered):
    """A new kind in one class: a constant force on the free head pulley."""

    mode: Literal["constant-force"] = "constant-force"
    force: PositiveOr = None
    action: ClassVar[str] = "start"

    def pulley_load(self):
        return np.array([[0.0, 1e3], [self.force, self.force]])


@pytest.fixture
def constant_force_kind():
    drive_kinds.DRIVE.register("constant-force", ConstantForce)  # (conftest's registries_restored
    # removes it after the test)


def test_a_new_drive_kind_is_one_class(constant_force_kind):
    """Registered, it is parsed, validated and run like the built-in ones, and equals the torque
    kind's force–time load of the same constant force."""
    new = loaded('mode = "constant-force"\nforce = 3e4', t_end=2.0)
    assert type(new.drive) is ConstantForce
    same = loaded('mode = "torque"\nforce = [[0, 3e4], [1e3, 3e4]]', t_end=2.0)
    a, b = simulate(new), simulate(same)
    assert float(abs(a.tension - b.tension).max()) == 0.0
    assert float(a.velocity.isel(time=-1, node=0)) > 0.01  # the force moved the belt
    with pytest.raises(ConfigError, match="drive.force = -1"):
        loaded('mode = "constant-force"\nforce = -1.0')


class StraightLine(drive_kinds.FreePulley, drive_kinds.Powered):
    """A motor on a straight force-speed line, F = 3e4·(1 - v/5), its controller registered
    with the model (the form of docs/architecture.md)."""

    mode: Literal["straight-line"] = "straight-line"
    action: ClassVar[str] = "start"


class StraightLineOnItsClass(StraightLine):
    """The same motor in the earlier form: the controller a method of its class."""

    mode: Literal["straight-line-method"] = "straight-line-method"

    def own_controller(self, cfg, nodes, n, resistance):
        return _straight_line(n)


def _straight_line(n):
    from types import SimpleNamespace

    from beltlab.experiments.model import drives

    line = SimpleNamespace(torque_curve=[[0.0, 3e4], [60 * 5.0 / (2 * np.pi), 0.0]], gear_ratio=1.0,
                           pulley_radius=1.0, efficiency=1.0)
    return drives.motor(line, n)


def test_a_drive_kind_is_data_and_its_forces_are_the_models():
    """A drive kind's own forces registered with ``model.drives.own_controller`` run as the same
    forces written as a method of the kind (the earlier form, still served), to the bit, and as
    the torque kind's same straight line; a take-up kind's pull likewise (``model.takeups``)."""
    from beltlab.experiments.model import drives
    from beltlab.experiments.model import takeups as takeup_physics

    drives.own_controller.register(StraightLine)(lambda drive, cfg, nodes, n, resistance: _straight_line(n))
    drive_kinds.DRIVE.register("straight-line", StraightLine)
    drive_kinds.DRIVE.register("straight-line-method", StraightLineOnItsClass)
    runs = [simulate(loaded(f'mode = "{mode}"', t_end=2.0))
            for mode in ("straight-line", "straight-line-method")]
    torque = simulate(loaded('mode = "torque"\ntorque_curve = [[0, 3e4], [%r, 0]]\ngear_ratio = 1.0\n'
                             'pulley_radius = 1.0' % (60 * 5.0 / (2 * np.pi)), t_end=2.0))
    assert float(abs(runs[0].tension - runs[1].tension).max()) == 0.0
    assert float(abs(runs[0].tension - torque.tension).max()) == 0.0
    assert float(runs[0].velocity.isel(time=-1, node=0)) > 0.01  # the motor moved the belt

    class Lever(takeups.Carriage):
        kind: Literal["lever"]

        def pull_and_friction(self, g):  # the earlier form
            return 1.0 * self.mass * g, 0.0

    takeups.TAKEUP.register("lever", Lever)
    gravity = loaded(t_end=2.0)
    lever = gravity.replace({"takeup.kind": "lever"})
    g = 9.81
    assert takeup_physics.make(lever.takeup, 25.0, g, 0.01, False) == \
        takeup_physics.make(gravity.takeup, 25.0, g, 0.01, False)


def test_every_number_of_every_section_has_its_unit():
    """The sections carry the units of their numeric keys (config.UNITS is built from them)."""
    from beltlab.experiments.scenario import sections, strands

    classes = [sections.Conveyor, sections.Belt, sections.LoadSection, sections.Brake, sections.Simulation,
               strands.Carry, strands.Return, drive_kinds.DriveUnit, *drive_kinds.KINDS.values(),
               *takeups.KINDS.values()]
    missing = [f"{cls.__name__}.{name}" for cls in classes for name, field in cls.model_fields.items()
               if "float" in str(field.annotation) and name not in cls.units]
    assert not missing, missing
    assert config.UNITS["drive.kp"] == "N s m-1" and config.UNITS["t_end"] == "s"


def test_the_drive_kind_states_itself_in_the_run_and_its_summary():
    from beltlab.experiments.runs.summary import format_summary

    coupling = '\nmode = "coupling"\nnominal_force = 2e4\nslip = 0.04\nstart_factor = 1.2'
    cfg = loaded(START + coupling, t_end=1.0)
    ds = simulate(cfg)
    line = "fluid coupling: 20 kN at slip 0.04, start factor 1.2; the motor follows the harrison profile " \
           "to 4 m/s in 10 s"
    assert ds.attrs["drive"] == line and f"  {line}\n" in format_summary(ds)


def test_a_scenario_is_a_value():
    """Equal when built from the same tables, hashable, and nothing behind it can be edited."""
    import pickle

    cfg = loaded()
    assert cfg == loaded() == cfg.replace({}) == pickle.loads(pickle.dumps(cfg))
    assert hash(cfg) == hash(loaded()) and cfg != cfg.replace({"t_end": 3.0})
    with pytest.raises(TypeError):
        cfg.raw["drive"]["speed"] = 1.0  # what replace and pickling rebuild from
    with pytest.raises(TypeError):
        cfg.law_object.values["eta"] = 5e7  # what the run uses


def test_a_registered_kind_travels_with_its_pickle(constant_force_kind):
    """A Dask worker that never registered the kind still rebuilds the scenario; a worker's
    ConfigError reaches the client whole."""
    import pickle

    blob = pickle.dumps(loaded('mode = "constant-force"\nforce = 3e4'))
    del drive_kinds.KINDS["constant-force"]
    assert type(pickle.loads(blob).drive) is ConstantForce
    error = pickle.loads(pickle.dumps(ConfigError("case.toml", "drive.speed", -1.0, "must be > 0")))
    assert str(error) == "case.toml: drive.speed = -1.0: must be > 0" and error.key == "drive.speed"


def test_numpy_numbers_and_close_law_parameters():
    import numpy as np

    cfg = loaded().replace({"elements": np.int64(40), "t_end": np.float64(3.0)})
    assert cfg.conveyor.elements == 40 and type(cfg.conveyor.elements) is int
    with pytest.raises(ConfigError, match=r"belt\.parameters\.etaa = 1\.0: unknown; did you mean 'eta'\?"):
        cfg.replace({"belt.parameters.etaa": 1.0})


def test_the_front_door_refuses_bad_paths_in_one_line(tmp_path):
    from beltlab.experiments import open_dataset

    cfg = loaded(t_end=0.5)
    (tmp_path / "folder.nc").mkdir()
    (tmp_path / "text.nc").write_text("not netCDF")
    for call, message in [(lambda: simulate(cfg, out=""), "out = '': must be a file name ending in .nc"),
                          (lambda: simulate(cfg, out=tmp_path / "folder.nc"), "is a folder"),
                          (lambda: open_dataset(tmp_path / "text.nc"), "is not a netCDF file written by")]:
        with pytest.raises(ConfigError, match=message) as e:
            call()
        assert "\n" not in str(e.value)


def test_replace_gives_integrator_options_to_the_integrator_that_runs():
    cfg = loaded()
    bdf = cfg.replace({"integrator": "bdf", "simulation.rtol": 1e-4})
    newmark = cfg.replace({"simulation.integrator": "newmark", "simulation.beta": 0.3})
    assert dict(bdf.integrator_options) == {"rtol": 1e-4}
    assert dict(newmark.integrator_options) == {"beta": 0.3}
    with pytest.raises(ConfigError, match=r"^arguments: simulation\.bdf\.theta = 1\.2: not an option of bdf"):
        cfg.replace({"integrator": "bdf", "simulation.theta": 1.2})


def test_optimize_start_and_fit_give_datasets():
    import pandas as pd

    from beltlab.experiments import fit, optimize_start

    ds = optimize_start(loaded(t_end=12.0), 10.0, points=1)
    peaks = ds.peak_tension.values
    assert ds.sizes["candidate"] >= 5 and (np.diff(peaks) >= 0).all()
    assert ds.peak_tension.attrs["units"] == "N"
    assert ds.attrs["reduction"] == pytest.approx(1 - peaks[0] / ds.attrs["default_peak_tension"])
    t = np.linspace(0.0, 5.0, 40)
    fitted = fit("maxwell", pd.DataFrame({"t": t, "G": 1e8 * np.exp(-t)}))
    assert fitted.attrs["data_file"] == "a pandas DataFrame"


CATALOGUES = ("covers.toml", "bearings.toml")  # cover and bearing tables, not scenarios


def test_reading_a_scenario_builds_no_conveyor(monkeypatch):
    """A TOML is read into data alone: with the conveyor's builder made to fail, every embedded
    config and published case still loads, and an override ``law`` (the equivalent-law rule needs
    the conveyor's first frequency) is refused there with a pointer to ``beltlab.load``, which
    converts it."""
    from importlib import resources

    from beltlab.experiments.model import conveyor, equivalent, loading

    def refuse(*args, **kwargs):
        raise AssertionError("a conveyor was built while reading a scenario")

    monkeypatch.setattr(conveyor, "build", refuse)
    monkeypatch.setattr(equivalent, "build", refuse)
    tables = [f for pkg in ("configs", "cases")
              for f in resources.files(f"beltlab.experiments.{pkg}").iterdir()
              if f.name.endswith(".toml") and f.name not in CATALOGUES]
    assert len(tables) >= 4
    for f in tables:
        assert isinstance(config.loads(f.read_text(), f.name), config.Scenario)
    with pytest.raises(ConfigError, match=r"^arguments: law = 'maxwell': .*beltlab\.load"):
        config.load(None, {"law": "maxwell"})
    with pytest.raises(AssertionError, match="a conveyor was built"):
        loading.load(None, {"law": "maxwell"})
    monkeypatch.undo()
    cfg = loading.load(None, {"law": "maxwell", "elements": 60})
    assert cfg.belt.law == "maxwell" and cfg.equivalent_to.startswith("voigt EA=")
