"""Running resistance that depends on speed, and the take-up's reeving and inertia."""

import numpy as np
import pytest
from conftest import small_config
from test_config import test_bad_config

from beltlab.derive.assembly import NodalFriction
from beltlab.experiments.model import energy
from beltlab.experiments.runs import run
from beltlab.experiments.scenario import config

CURVE = "resistance_curve = [[0, 0], [1, 800.0], [4, 1500.0], [6, 1600.0]]"
RETURN_CURVE = "resistance_curve = [[0, 200.0], [4, 300.0]]"  # starts above 0: a Coulomb step


def curve_friction():
    speeds = np.array([0.0, 0.5, 1.0, 3.0])
    curves = np.array([[0.0, 10.0, 15.0, 18.0], [0.0, 4.0, 4.0, 9.0]])
    return NodalFriction(np.zeros(2), np.array([3.0, 0.0]), 0.01, speeds=speeds, curves=curves)


def test_curve_tangent_matches_finite_differences():
    nf = curve_friction()
    for v in (np.array([0.2, -0.7]), np.array([-2.0, 2.5]), np.array([4.0, -0.004])):
        f, dfdv = nf(0.0, v)
        h = 1e-7
        numeric = (nf(0.0, v + h)[0] - nf(0.0, v - h)[0]) / (2 * h)
        assert np.allclose(dfdv, numeric, rtol=1e-6, atol=1e-6)


def test_curve_is_odd_and_held_beyond_the_table():
    nf = curve_friction()
    v = np.array([0.75, 0.25])
    assert np.allclose(nf(0.0, v)[0], -nf(0.0, -v)[0])
    # 12.5 N by hand at 0.75 m/s (between 10 and 15), plus the constant 3 N; 2 N at 0.25 m/s
    assert np.allclose(nf.resistance_force(0.0, v), [3.0 + 12.5, 2.0], rtol=1e-12)
    assert np.allclose(nf.resistance_force(0.0, np.array([9.0, 9.0])), [21.0, 9.0])


def test_a_curve_from_zero_breaks_away_without_a_step():
    nf = NodalFriction(np.zeros(1), np.zeros(1), 0.01, speeds=np.array([0.0, 1.0]),
                       curves=np.array([[0, 100.0]]))
    for v in (1e-4, 1e-3, 1e-2):  # never above the curve, 100·v: no step at v_eps = 1 cm/s
        assert 0 < -float(nf(0.0, np.array([v]))[0][0]) <= 100.0 * v


def running_config(**changes):
    text = small_config(eta=2.0e7, t_end=40.0, carry_res=CURVE, return_res=RETURN_CURVE, **changes)
    return config.loads(text)


def test_steady_drive_force_is_the_curve_at_design_speed():
    ds = run.simulate(running_config(), progress=False)
    # the strand totals read off the tables at 4 m/s, by hand: 1500 N + 300 N
    steady = float(ds.drive_force.sum("drive").sel(time=slice(30, None)).mean())
    assert steady == pytest.approx(1800.0, rel=2e-3)
    assert ds.attrs["time_stepping"] == "compiled"  # the speed tables run in the compiled loop
    assert energy.relative_residual(ds) < 2e-3


def test_constant_configs_are_unchanged_by_the_new_models():
    """A curve that is flat at the strand totals from rest equals `resistance` (same tanh step)."""
    flat = small_config(carry_res="resistance_curve = [[0, 900.0], [8, 900.0]]",
                        return_res="resistance_curve = [[0, 300.0], [8, 300.0]]")
    const = small_config(carry_res="resistance = 900.0", return_res="resistance = 300.0")
    a, b = (run.simulate(config.loads(t), progress=False) for t in (flat, const))
    assert np.allclose(a.tension, b.tension, rtol=1e-8, atol=1e-3)


def takeup_run(mass, reeving, inertia=0.0):
    tk = f'kind = "gravity"\nmass = {mass}\nposition = 50.0\nreeving = {reeving}\ninertia = {inertia}'
    return run.simulate(config.loads(small_config(eta=2.0e7, t_end=60.0, takeup=tk)), progress=False)


def test_reeving_four_with_twice_the_mass_keeps_the_tensions_and_halves_the_travel():
    two, four = takeup_run(8000.0, 2), takeup_run(16000.0, 4)
    late = dict(time=slice(45, None))
    assert np.allclose(two.tension.sel(**late).mean("time"), four.tension.sel(**late).mean("time"), rtol=2e-3)
    y2, y4 = (float(d.takeup_displacement.sel(**late).mean()) for d in (two, four))
    assert y4 == pytest.approx(y2 / 2, rel=5e-3)
    # the belt's force on the carriage balances its weight: (reeving/2)(T_a + T_b) = M g
    assert float(four.takeup_force.sel(**late).mean()) == pytest.approx(16000.0 * 9.81, rel=2e-3)


def test_takeup_inertia_adds_mass_not_weight():
    ds = takeup_run(8000.0, 2, inertia=3000.0)
    assert float(ds.tension.isel(time=0).mean()) == pytest.approx(8000.0 * 9.81 / 2, rel=1e-9)
    slow = run.build(config.loads(small_config(
        takeup='kind = "gravity"\nmass = 8000.0\nposition = 50.0\ninertia = 3000.0'))).ring
    assert slow.mass.diagonal()[slow.n] == 11000.0


START = '[carry]\nidlers = 20.0\nload = 60.0\nfriction = 0.025'
INDENT = ('[carry]\nidlers = 20.0\nload = 60.0\nresistance_model = "indentation"\n'
          'idler_diameter = 0.133\nidler_spacing = 1.2')

BAD_RUNNING = [
    ("curve not increasing",
     (START, START.replace("friction = 0.025", "resistance_curve = [[0, 0], [2, 5], [1, 6]]")),
     "carry.resistance_curve"),
    ("curve not from rest", (START, START.replace("friction = 0.025", "resistance_curve = [[1, 0], [2, 5]]")),
     "carry.resistance_curve"),
    ("curve negative", (START, START.replace("friction = 0.025", "resistance_curve = [[0, 0], [2, -5]]")),
     "carry.resistance_curve"),
    ("two resistance models", (START, START + '\nresistance_model = "indentation"'),
     "carry.friction/resistance_model"),
    ("unknown resistance model", (START, START.replace("friction = 0.025", 'resistance_model = "magic"')),
     "carry.resistance_model"),
    ("indentation without a cover", (START, INDENT), "belt.cover"),
    ("roll diameter not positive", (START, INDENT.replace("0.133", "0.0")), "carry.idler_diameter"),
    ("idler drag without breakaway", (START, INDENT + "\nidler_drag = 2.0"), "carry.breakaway_speed"),
    ("roll diameter without the model", (START, START + "\nidler_diameter = 0.133"), "carry.idler_diameter"),
    ("reeving odd", ("position = 50.0", "position = 50.0\nreeving = 3"), "takeup.reeving"),
    ("negative takeup inertia", ("position = 50.0", "position = 50.0\ninertia = -1.0"), "takeup.inertia"),
]


@pytest.mark.parametrize("name,change,key", BAD_RUNNING, ids=[b[0] for b in BAD_RUNNING])
def test_bad_running_configs(tmp_path, capsys, name, change, key):
    test_bad_config(tmp_path, capsys, name, change, key)


COUPLING = ('profile = "harrison"', 'profile = "harrison"\nmode = "coupling"\nnominal_force = {F}\n'
            'slip = 0.02\nstart_factor = 1.5')


def coupling_config(F, factor=1.5, **changes):
    text = small_config(**{"eta": 2.0e7, "t_end": 60.0, "carry_res": "resistance = 900.0",
                           "return_res": "resistance = 300.0", **changes})
    return config.loads(text.replace(*COUPLING).replace("{F}", str(F)).replace("1.5", str(factor)))


def test_coupling_slips_its_nominal_slip_at_its_nominal_force():
    # a coupling whose nominal force is the running resistance (1200 N) runs at V·(1 - s_n); a
    # large start factor lets it reach speed within the run
    ds = run.simulate(coupling_config(1200.0, factor=20.0, t_end=150.0, output_interval=0.5), progress=False)
    late = float(ds.velocity.isel(node=0).sel(time=slice(140, None)).mean())
    assert late == pytest.approx(4.0 * 0.98, rel=3e-4)


def test_coupling_tangent_matches_finite_differences():
    conv = run.build(coupling_config(1500.0))
    x, v = np.zeros(conv.n), np.full(conv.n, 1.7)
    f, _, Cc = conv.ring.controller(5.0, x, v)
    h = 1e-6
    up, down = v.copy(), v.copy()
    up[0] += h
    down[0] -= h
    numeric = (conv.ring.controller(5.0, x, up)[0][0] - conv.ring.controller(5.0, x, down)[0][0]) / (2 * h)
    assert -Cc.toarray()[0, 0] == pytest.approx(numeric, rel=1e-6)
    # at stall (pulley at rest, motor at full speed) it gives the start factor times F_n, nearly
    f = conv.ring.controller(20.0, x, np.zeros(conv.n))[0][0]
    assert f == pytest.approx(1.5 * 1500.0, rel=1e-3)


BAD_COUPLING = [
    ("coupling without slip", (COUPLING[0], COUPLING[1].replace("slip = 0.02\n", "")), "drive.slip"),
    ("start factor not above 1", (COUPLING[0], COUPLING[1].replace("1.5", "0.9")), "drive.start_factor"),
    ("slip key without coupling", ('profile = "harrison"', 'profile = "harrison"\nslip = 0.02'),
     "drive.slip"),
]


@pytest.mark.parametrize("name,change,key", BAD_COUPLING, ids=[b[0] for b in BAD_COUPLING])
def test_bad_coupling_configs(tmp_path, capsys, name, change, key):
    test_bad_config(tmp_path, capsys, name, (change[0], change[1].replace("{F}", "1200.0")), key)


COVER = ('[belt.cover]\nlaw = "zener"\nthickness = 0.005\n'
         '[belt.cover.parameters]\nEA = 8.0e6\nEA1 = 4.0e6\neta1 = 4.0e3\n')


def test_indentation_config_runs_and_its_drive_force_balances_the_cover_resistance():
    # A config with resistance_model = "indentation" and its [belt.cover] loads from TOML (the
    # tables are read-only there) and runs.  At steady speed on a level belt the drive force is
    # the sum of the resistances (momentum): the return strand's total, and per carry roll the
    # cover's rolling resistance under the weight of belt and load, from derive.indentation.
    from beltlab.derive.indentation import resistance
    from beltlab.experiments.scenario.cover import parse_cover

    text = small_config(t_end=40.0, carry_res="", return_res="resistance = 300.0", eta=5.0e7)
    text = text.replace("load = 60.0", INDENT.split("[carry]\nidlers = 20.0\n")[1])
    text = text.replace("breaking_strength = 2.0e6", "breaking_strength = 2.0e6\nwidth = 1.0\n")
    text = text.replace("[belt.parameters]", COVER + "\n[belt.parameters]")
    ds = run.simulate(config.loads(text))
    cover = parse_cover({"law": "zener", "thickness": 0.005,
                         "parameters": {"EA": 8.0e6, "EA1": 4.0e6, "eta1": 4.0e3}}, "t.toml")
    per_roll = resistance(cover, 0.133, (40.0 + 60.0) * 9.81 * 1.2, 1.0, np.array([4.0]))[0]
    expected = 300.0 + per_roll * 500.0 / 1.2
    steady = float(ds["drive_force"].sel(time=slice(30.0, 40.0)).mean())  # (eta: the take-up mode damped)
    assert steady == pytest.approx(expected, rel=1e-4)
