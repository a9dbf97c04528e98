"""Bad input: one line naming the key, exit code 2, no output file."""

import subprocess
import sys
from importlib import resources

import pytest
from conftest import small_config

from beltlab.experiments.errors import ConfigError
from beltlab.experiments.interface.cli import main
from beltlab.experiments.scenario import config

BASE = small_config()

# (name, text change (old, new), key the message must name)
BAD = [
    ("unknown key", ('name = "small"', 'name = "small"\nlenght = 3.0'), "conveyor.lenght"),
    ("unknown section", ("[drive]", "[drives]\n[drive]"), "[drives]"),
    ("negative mass", ("mass = 40.0", "mass = -40.0"), "belt.mass"),
    ("odd elements", ("elements = 20", "elements = 21"), "conveyor.elements"),
    ("too few elements", ("elements = 20", "elements = 2"), "conveyor.elements"),
    ("takeup on carry strand", ("position = 50.0", "position = 700.0"), "takeup.position"),
    ("takeup at the drive", ("position = 50.0", "position = 1.0"), "takeup.position"),
    ("negative EA", ("EA = 1.0e8", "EA = -1.0e8"), "belt.parameters.EA"),
    ("negative eta", ("eta = 1000000.0", "eta = -1.0"), "belt.parameters.eta"),
    ("unknown law parameter", ("EA = 1.0e8", "EA = 1.0e8\nE = 3.0"), "belt.parameters.E"),
    ("missing law parameter", ("EA = 1.0e8", ""), "belt.parameters.EA"),
    ("unknown law", ('law = "voigt"', 'law = "hooke"'), "belt.law"),
    ("string for number", ("length = 500.0", 'length = "long"'), "conveyor.length"),
    ("nan", ("length = 500.0", "length = nan"), "conveyor.length"),
    ("zero dt", ("dt = 0.01", "dt = 0.0"), "simulation.dt"),
    ("negative t_end", ("t_end = 20.0", "t_end = -5.0"), "simulation.t_end"),
    ("dt above output interval", ("dt = 0.01", "dt = 0.5"), "simulation.dt"),
    ("zero speed", ("speed = 4.0", "speed = 0.0"), "drive.speed"),
    ("zero start time", ("start_time = 10.0", "start_time = 0.0"), "drive.start_time"),
    ("unknown profile", ('profile = "harrison"', 'profile = "cubic"'), "drive.profile"),
    ("resistance and friction", ("[return]", "[return]\nresistance = 5.0"), "return.resistance/friction"),
    ("load on return strand", ("idlers = 10.0", "idlers = 10.0\nload = 5.0"), "return.load"),
    ("piecewise without points", ('profile = "harrison"', 'profile = "piecewise"'), "drive.points"),
    ("piecewise times not increasing",
     ('profile = "harrison"', 'profile = "piecewise"\npoints = [[0, 0], [5, 2], [4, 4]]'), "drive.points"),
    ("unknown integrator option", ("dt = 0.01", "dt = 0.01\nbeta = 0.25"), "simulation.beta"),
    ("bad theta", ("dt = 0.01", "dt = 0.01\ntheta = 0.5"), "theta"),
    ("fixed takeup with a mass", ('kind = "gravity"', 'kind = "fixed"\ntension = 1e4'), "takeup.mass"),
    ("not TOML", ("[conveyor]", "[conveyor"), "file"),
]


def changed(change) -> str:
    """BASE with one (old, new) change, or with each of a tuple of them."""
    text = BASE
    for old, new in (change if isinstance(change[0], tuple) else (change,)):
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize("name,change,key", BAD, ids=[b[0] for b in BAD])
def test_bad_config(tmp_path, capsys, name, change, key):
    path = tmp_path / "bad.toml"
    path.write_text(changed(change))
    out = tmp_path / "out.nc"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert key in err and "error" in err, err
    assert not out.exists() and list(tmp_path.iterdir()) == [path]


def test_messages_are_distinct():
    messages = set()
    for _, change, _ in BAD:
        with pytest.raises(ConfigError) as e:
            config.loads(changed(change))
        messages.add(str(e.value))
    assert len(messages) == len(BAD)


def test_unknown_key_suggests_the_closest():
    with pytest.raises(ConfigError, match="did you mean 'length'"):
        config.loads(BASE.replace('name = "small"', 'name = "small"\nlenght = 3.0'))


@pytest.mark.parametrize("flag,value,key", [("--dt", "-1", "--dt"), ("--elements", "7", "--elements"),
                                            ("--law", "hooke", "--law"), ("--t-end", "0", "--t-end"),
                                            ("--integrator", "euler", "--integrator")])
def test_bad_flag(tmp_path, capsys, flag, value, key):
    out = tmp_path / "x.nc"
    assert main(["run", flag, value, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not out.exists()


def test_existing_output_needs_force(tmp_path, capsys, write_config):
    path = write_config(t_end=0.5)
    out = tmp_path / "x.nc"
    out.write_text("older")
    assert main(["run", str(path), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert out.read_text() == "older"
    assert main(["run", str(path), "--out", str(out), "--force"]) == 0
    assert out.read_bytes()[:4] == b"\x89HDF"


def test_cli_process_exit_code(tmp_path):
    """The installed console entry point, as a user runs it: one line, exit 2, no traceback."""
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace("mass = 40.0", "mass = -40.0"))
    p = subprocess.run([sys.executable, "-m", "beltlab.experiments.interface.cli", "run", str(path), "--out",
                        str(tmp_path / "o.nc")], capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "belt.mass = -40.0" in p.stderr
    assert "Traceback" not in p.stderr


START = 'start_time = 10.0\nprofile = "harrison"'
TWO_DRIVES = (("[drive]", "[[drive]]"),
              (START, START + '\nmode = "controlled"\nkp = 1e5\nki = 1e4\nshare = 0.5'),
              ("[takeup]", "[[drive]]\nposition = 950.0\nshare = 0.5\n\n[takeup]"))
TORQUE = ('mode = "torque"\ntorque_curve = [[0, 300], [1000, 330], [1400, 300], {}[1500, 0]]\n'
          'gear_ratio = 20.0\npulley_radius = 0.5')

MORE_BAD = [
    ("elements not whole", ("elements = 20", "elements = 20.5"), "conveyor.elements"),
    ("negative friction", ("friction = 0.025", "friction = -0.1"), "carry.friction"),
    ("negative idlers", ("idlers = 20.0", "idlers = -2.0"), "carry.idlers"),
    ("negative inertia", ("inertia = 2000.0", "inertia = -1.0"), "drive.inertia"),
    ("output interval above t_end", ("output_interval = 0.1", "output_interval = 50.0"),
     "simulation.output_interval"),
    ("unknown takeup kind", ('kind = "gravity"', 'kind = "screw"'), "takeup.kind"),
    ("gravity takeup without mass", ("mass = 8000.0\n", ""), "takeup.mass"),
    ("negative v_eps", ("dt = 0.01", "dt = 0.01\nv_eps = -1.0"), "simulation.v_eps"),
    ("boolean for a number", ("speed = 4.0", "speed = true"), "drive.speed"),
    ("unknown drive mode", ("speed = 4.0", 'speed = 4.0\nmode = "magnetic"'), "drive.mode"),
    ("elevation outside the strand", ("load = 60.0", "load = 60.0\nelevation = [[0, 0], [600, 10]]"),
     "carry.elevation = [600, 10]"),
    ("elevation x not increasing",
     ("load = 60.0", "load = 60.0\nelevation = [[0, 0], [300, 5], [200, 6], [500, 9]]"), "carry.elevation"),
    ("elevation too steep", ("load = 60.0", "load = 60.0\nelevation = [[0, 0], [10, 20], [500, 30]]"),
     "carry.elevation = [10, 20]"),
    ("lift and elevation", ("load = 60.0", "load = 60.0\nlift = 5.0\nelevation = [[0, 0], [500, 5]]"),
     "carry.lift"),
    ("load section beyond the carry strand",
     ("[return]", "[[carry.load_section]]\nstart = 100.0\nend = 700.0\nload = 5.0\n[return]"),
     "carry.load_section[0].end = 700"),
    ("load section starting beyond the carry strand",
     ("[return]", "[[carry.load_section]]\nstart = 600.0\nend = 700.0\nload = 5.0\n[return]"),
     "carry.load_section[0].start = 600"),
    ("load section start after end",
     ("[return]", "[[carry.load_section]]\nstart = 300.0\nend = 200.0\nload = 5.0\n[return]"),
     "carry.load_section[0].end = 200"),
    ("negative section load",
     ("[return]", "[[carry.load_section]]\nstart = 100.0\nend = 200.0\nload = -5.0\n[return]"),
     "carry.load_section[0].load"),
    ("drives at the same node", TWO_DRIVES + (("position = 950.0", "position = 10.0"),),
     "drive[1].position = 10"),
    ("second drive beyond the loop", TWO_DRIVES + (("position = 950.0", "position = 1000.0"),),
     "drive[1].position = 1000"),
    ("unknown key of a second drive", TWO_DRIVES + (("position = 950.0", "position = 950.0\npositon = 1.0"),),
     "drive[1].positon"),
    ("shares not summing to 1", TWO_DRIVES + (("share = 0.5\n", "share = 0.7\n"),), "drive[1].share = 0.5"),
    ("share on one drive only", TWO_DRIVES + (("share = 0.5\n", ""),), "drive.share = (missing)"),
    ("non-positive share", TWO_DRIVES + (("share = 0.5\n", "share = 0.0\n"),), "drive.share = 0"),
    ("several velocity drives", TWO_DRIVES + (('mode = "controlled"', 'mode = "velocity"'),), "[[drive]]"),
    ("delay on the first drive", TWO_DRIVES + (("share = 0.5\n", "share = 0.5\ndelay = 2.0\n"),),
     "drive.delay"),
    ("controlled without gains", (START, 'start_time = 10.0\nmode = "controlled"'), "drive.kp"),
    ("negative ki", (START, 'start_time = 10.0\nmode = "controlled"\nkp = 1e5\nki = -1.0'), "drive.ki"),
    ("zero max_force", (START, 'start_time = 10.0\nmode = "controlled"\nkp = 1e5\nki = 1e4\nmax_force = 0.0'),
     "drive.max_force"),
    ("max_force on a velocity drive", (START, START + "\nmax_force = 5e4"), "drive.max_force"),
    ("stop outside controlled", (START, START + '\naction = "stop"'), "drive.action"),
    ("stop without stop_time", (START, 'mode = "controlled"\nkp = 1e5\nki = 1e4\naction = "stop"'),
     "drive.stop_time"),
    ("torque curve rising past breakdown", (START, TORQUE.format("[1450, 310], ")), "drive.torque_curve"),
    ("torque curve speeds not increasing", (START, TORQUE.format("[900, 310], ")), "drive.torque_curve"),
    ("torque curve without gear ratio", (START, TORQUE.format("").replace("gear_ratio = 20.0\n", "")),
     "drive.gear_ratio"),
    ("force and torque curve", (START, TORQUE.format("") + "\nforce = [[0, 1e4], [10, 1e4]]"),
     "drive.force/torque_curve"),
    ("efficiency above 1", (START, TORQUE.format("") + "\nefficiency = 1.2"), "drive.efficiency"),
    ("brake force not positive", (START, 'mode = "coast"\nbrake_force = -100.0'), "drive.brake_force"),
    ("load section not a table array", ("load = 60.0", "load = 60.0\nload_section = 3.0"),
     "carry.load_section"),
]


@pytest.mark.parametrize("name,change,key", MORE_BAD, ids=[b[0] for b in MORE_BAD])
def test_more_bad_configs(tmp_path, capsys, name, change, key):
    test_bad_config(tmp_path, capsys, name, change, key)


def test_table_has_at_least_30_distinct_cases():
    messages = set()
    for _, change, _ in BAD + MORE_BAD:
        with pytest.raises(ConfigError) as e:
            config.loads(changed(change))
        messages.add(str(e.value))
    assert len(BAD + MORE_BAD) >= 30 and len(messages) == len(BAD + MORE_BAD)


def test_a_key_a_flag_made_wrong_names_the_flag_too(tmp_path, capsys):
    # the embedded default's take-up position is fine at 200 elements, outside the return strand's
    # allowed range at 20 (250 m elements): the error names the config's key and the flag
    assert main(["run", "--elements", "20", "--out", str(tmp_path / "x.nc")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "takeup.position = 50.0" in err and "(with --elements 20)" in err
    bad = tmp_path / "bad.toml"  # an error of the file's own is not blamed on a flag beside it
    bad.write_text(resources.files("beltlab.experiments.configs").joinpath("dt1307.toml").read_text()
                   .replace('law = "voigt"', 'law = "voigtt"'))
    assert main(["run", str(bad), "--t-end", "1", "--out", str(tmp_path / "x.nc")]) == 2
    err = capsys.readouterr().err
    assert "belt.law = 'voigtt'" in err and "(with" not in err


def test_an_implausible_din_friction_is_warned_about_and_accepted():
    from conftest import small_config

    with pytest.warns(UserWarning, match=r"carry.friction = 2: outside 0.005-0.08"):
        cfg = config.loads(small_config(carry_res="friction = 2.0"))
    assert cfg.carry.friction == 2.0
