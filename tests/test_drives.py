"""Drives: a PI speed controller (against the rigid-body response of the loop), several drives
sharing the demand (against the DIN sum), a motor torque–speed curve (steady speed by brentq)
and a controlled ramp-down stop."""

import dataclasses

import numpy as np
import pytest
from conftest import small_config
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from beltlab.experiments.model import energy, profiles
from beltlab.experiments.model.conveyor import build
from beltlab.experiments.runs import run
from beltlab.experiments.scenario import config

V = 4.0


def controlled(extra="", more_drives="", **changes):
    """The small conveyor, its drive speed-controlled; ``more_drives`` are [[drive]] tables."""
    text = small_config(**changes).replace('profile = "harrison"',
                                           'profile = "harrison"\nmode = "controlled"\n' + extra)
    if more_drives:
        text = text.replace("[drive]\n", "[[drive]]\n", 1) + more_drives
    return config.loads(text)


SHORT = dict(length=100.0, elements=10, takeup='kind = "fixed"\ntension = 20000.0', eta=1.0e6)


def rigid_response(cfg, t, max_force=np.inf, clamp=np.inf):
    """The loop as one rigid mass under the same PI law: M v' = F(u) - ΣR tanh(v/v_eps)."""
    conv = build(cfg)
    M, R, eps = conv.ring.node_mass.sum(), conv.node_resistance.sum(), cfg.simulation["v_eps"]
    kp, ki = cfg.drive["kp"], cfg.drive["ki"]
    ref = profiles.make(cfg.drive)

    def rhs(time, y):
        xr, vr, _ = ref(time)
        u = kp * (vr - y[1]) + np.clip(ki * (xr - y[0]), -clamp, clamp)
        F = u if np.isinf(max_force) else max_force * np.tanh(u / max_force)
        return [y[1], (F - R * np.tanh(y[1] / eps)) / M]
    return solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-9, atol=1e-12, method="LSODA").y[1]


@pytest.mark.parametrize("max_force", [np.inf, 9000.0])
def test_controlled_start_follows_the_rigid_pi_response(max_force):
    limit = "" if np.isinf(max_force) else f"max_force = {max_force}"
    cfg = controlled(f"kp = 5.0e4\nki = 2.0e4\n{limit}", t_end=60.0, **SHORT)
    ds = run.simulate(cfg, progress=False)
    mean_v = ds.velocity.mean("node").values
    expected = rigid_response(cfg, ds.time.values, max_force)
    assert np.max(np.abs(mean_v - expected)) < 0.02 * V
    assert mean_v[-1] == pytest.approx(V, rel=1e-3)  # the integral removes the steady error
    reached = float(ds.time[np.argmax(mean_v >= 0.99 * V)])
    if np.isinf(max_force):
        assert reached < cfg.drive["start_time"] + 1.5
    else:
        assert float(ds.drive_force.max()) <= max_force
        assert reached > cfg.drive["start_time"] + 3  # force-limited: a longer start
        assert mean_v.max() > 1.05 * V  # no anti-windup: it makes up the position error after


def test_anti_windup_clamps_the_integral_and_cuts_the_overshoot():
    """With the integral term clamped to the drive's limit the force-limited start follows the
    rigid-body PI response with the same clamp, and overshoots less than without it."""
    base = "kp = 5.0e4\nki = 2.0e4\nmax_force = 9000.0"
    free, clamped = (controlled(base + extra, t_end=60.0, **SHORT) for extra in ("", "\nanti_windup = true"))
    a, b = (run.simulate(c, progress=False) for c in (free, clamped))
    mean_a, mean_b = a.velocity.mean("node").values, b.velocity.mean("node").values
    expected = rigid_response(clamped, b.time.values, 9000.0, clamp=9000.0)
    assert np.max(np.abs(mean_b - expected)) < 0.02 * V
    assert mean_b.max() - V < 0.5 * (mean_a.max() - V)


def test_two_drives_split_the_effective_tension_by_share():
    """A head drive and a tail drive (s = L), shares 2:1.  Each pulley's force is read off the
    tension field, from its node's balance F_k = T_in - T_out + R_k, and must be its share of
    the DIN 22101 effective tension."""
    L, n = 500.0, 20
    slip = "wrap_angle = 200.0\nfriction = 0.35"
    cfg = controlled(f"kp = 2.0e5\nki = 5.0e4\nshare = 0.6666666666666666\n{slip}",
                     f"\n[[drive]]\nposition = {L}\ninertia = 1000.0\nshare = 0.3333333333333333\n"
                     f"{slip}\n", t_end=40.0, eta=2.0e7)
    ds = run.simulate(cfg, progress=False)
    head, tail = list(ds.drive_node.values)
    assert (head, tail) == (0, n // 2)
    T = ds.tension.isel(time=slice(-20, None)).mean("time").values
    R = ds.node_resistance.values
    FU = 0.025 * 9.81 * L * ((40 + 20 + 60) + (40 + 10))  # DIN 22101 with C = 1, level
    for node, share in ((head, 2 / 3), (tail, 1 / 3)):
        assert T[node - 1] - T[node] + R[node] == pytest.approx(share * FU, rel=0.01)
    F = ds.drive_force.isel(time=slice(-20, None)).mean("time").values
    assert F.sum() == pytest.approx(FU, rel=0.01)
    # per-drive slip: each pulley's own tensions, the tight side entering it
    T = ds.tension.isel(time=-1)
    limit = np.exp(0.35 * np.radians(200.0))
    np.testing.assert_allclose(ds.slip_margin.isel(time=-1),
                               [limit / (T[n - 1] / T[0]), limit / (T[tail - 1] / T[tail])], rtol=1e-12)


def test_torque_curve_steady_speed_is_where_the_belt_force_meets_the_resistance():
    curve = [[0, 300.0], [1000, 330.0], [1400, 300.0], [1500, 0.0]]
    i, R, eta = 20.0, 0.5, 0.95
    text = small_config(t_end=25.0, **SHORT).replace("start_time = 10.0\n", "").replace(
        'profile = "harrison"', f'mode = "torque"\ntorque_curve = {curve}\ngear_ratio = {i}\n'
        f'pulley_radius = {R}\nefficiency = {eta}')
    cfg = config.loads(text)
    ds = run.simulate(cfg, progress=False)
    conv = build(cfg)
    rpm, T = np.array(curve).T

    def force(v):  # the motor's torque at ω_m = v·i/R, through the gearbox to the belt
        return eta * np.interp(v * i / R * 60 / (2 * np.pi), rpm, T) * i / R
    resistance = conv.node_resistance.sum()
    v_steady = brentq(lambda v: force(v) - resistance * np.tanh(v / 0.01), 1.0, 4.5)
    assert float(ds.velocity.isel(time=-1).mean()) == pytest.approx(v_steady, rel=2e-3)
    assert float(ds.drive_force.isel(time=0, drive=0)) == pytest.approx(eta * 300.0 * i / R)


def wound_rotor_config(steps, t_end: float = 25.0, **more) -> config.Scenario:
    text = small_config(t_end=t_end, **SHORT).replace("start_time = 10.0\n", "").replace(
        'profile = "harrison"', 'mode = "wound_rotor"\nsynchronous_speed = 1000.0\nbreakdown_torque = 150.0\n'
        f'rotor_steps = {steps}\nmotors = 2\ngear_ratio = 20.0\npulley_radius = 0.5\nefficiency = 0.95')
    return config.loads(text, overrides=more or None)


def kloss_force(v, s_b, motors=2, Tb=150.0, i=20.0, R=0.5, eta=0.95, n_s=1000.0):
    """The belt force of the test's motors, from Kloss's formula written out."""
    s = 1 - v * i / R / (n_s * 2 * np.pi / 60)
    return motors * eta * 2 * Tb / (s / s_b + s_b / s) * i / R


def test_wound_rotor_runs_where_kloss_meets_the_resistance_on_each_step():
    """A first resistor step, then the rotor short-circuited: on each the belt settles where the
    Kloss torque (written out here) meets the running resistance, and at standstill the drive's
    force is Kloss's at slip 1."""
    cfg = wound_rotor_config([[0, 2.0], [50.0, 0.2]], t_end=70.0)
    ds = run.simulate(cfg, progress=False)
    resistance = build(cfg).node_resistance.sum()
    for t, s_b, hi in ((49.9, 2.0, 1.0), (70.0, 0.2, 1.05)):
        v_steady = brentq(lambda v, s_b=s_b: kloss_force(v, s_b) - resistance * np.tanh(v / 0.01), 0.05,
                          hi * 1000 * 2 * np.pi / 60 * 0.5 / 20 * 0.999)
        v = float(ds.velocity.sel(time=t, method="nearest").mean())
        assert v == pytest.approx(v_steady, rel=5e-3), (t, v, v_steady)
    assert float(ds.drive_force.isel(time=0, drive=0)) == pytest.approx(kloss_force(0.0, 2.0), rel=1e-12)
    assert ds.attrs["time_stepping"] == "compiled"


def test_wound_rotor_compiled_equals_the_reference():
    cfg = wound_rotor_config([[0, 2.0], [5.0, 0.2]], t_end=8.0)
    fast = run.simulate(cfg, progress=False)
    ref = run.simulate(config.replace(cfg, {"simulation.compiled": False}), progress=False)
    assert float(abs(fast.tension - ref.tension).max()) <= 1e-8 * float(abs(ref.tension).max())


def test_wound_rotor_steps_that_add_resistance_are_refused():
    with pytest.raises(config.ConfigError, match="rotor_steps.*fall strictly"):
        wound_rotor_config([[0, 0.2], [5.0, 2.0]])


def controlled_stop(stop_time: float, t_end: float) -> config.Scenario:
    return config.loads(small_config(t_end=t_end, eta=2.0e7).replace("start_time = 10.0\n", "").replace(
        'profile = "harrison"', f'profile = "linear"\nmode = "controlled"\naction = "stop"\n'
        f"stop_time = {stop_time}\nkp = 2.0e5\nki = 5.0e4").replace("position = 50.0",
                                                                    "position = 50.0\ntravel = 0.05"))


def test_controlled_stop_ramps_down_in_the_stop_time_and_holds():
    cfg = controlled_stop(12.0, 25.0)
    ds = run.simulate(cfg, progress=False)
    conv = build(cfg)
    v = ds.velocity.mean("node")
    assert float(ds.velocity.isel(time=0).min()) == V  # from steady running
    # steady running at t = 0: the drive node's tension jump pays the whole running resistance
    T0, R = ds.tension.isel(time=0).values, conv.node_resistance
    assert T0[-1] - T0[0] + R[0] == pytest.approx(R.sum(), rel=1e-6)
    assert float(np.abs(ds.acceleration.isel(time=0)).max()) < 1e-6
    assert float(v.sel(time=6.0)) == pytest.approx(V / 2, abs=0.03 * V)  # on the linear ramp
    stopped = float(ds.time[np.argmax(v.values <= 0.01 * V)])
    assert stopped == pytest.approx(12.0, abs=1.0)
    after = ds.sel(time=slice(15.0, None))
    assert float(np.abs(after.velocity).max()) < 0.01 * V  # at rest, held by the controller
    assert "sag_margin" not in ds or float(ds.sag_margin.min()) > 0
    assert float(ds.takeup_force.min()) > 0 and int(ds.slack.max()) == 0
    assert int(ds.takeup_overtravel.max()) == 0


def test_a_controlled_stop_is_written_by_the_cli(tmp_path, capsys):
    from beltlab.experiments.interface.cli import main

    path = tmp_path / "stop.toml"
    path.write_text(controlled_stop(12.0, 14.0).text)
    assert main(["run", str(path), "--out", str(tmp_path / "stop.nc")]) == 0
    assert "at rest (1 % of speed) at" in capsys.readouterr().out


def test_too_fast_controlled_stop_is_flagged_by_the_checks():
    with pytest.warns(UserWarning, match="slack belt"), pytest.warns(UserWarning, match="take-up overtravel"):
        ds = run.simulate(controlled_stop(1.0, 4.0), progress=False)
    assert int(ds.slack.max()) == 1 and int(ds.takeup_overtravel.max()) == 1


def test_drive_work_of_two_drives_closes_the_energy_budget():
    """Each drive's recorded force times its own pulley speed: the budget closes only if both are right."""
    cfg = controlled("kp = 2.0e5\nki = 5.0e4\nshare = 0.5", "\n[[drive]]\nposition = 950.0\nshare = 0.5\n"
                     "delay = 1.0\n", t_end=6.0, dt=0.002, output_interval=0.002, start_time=4.0)
    ds = run.simulate(cfg, progress=False)
    assert float(ds.drive_force.isel(drive=1).sel(time=0.5)) == 0.0  # before its delay
    assert float(ds.drive_force.isel(drive=1).max()) > 0
    assert energy.relative_residual(ds) < 1e-3


def test_too_weak_drives_are_warned_about():
    with pytest.warns(UserWarning, match="cannot reach the design speed"):
        build(controlled("kp = 2.0e5\nki = 5.0e4\nmax_force = 1000.0"))


def test_two_drive_example_runs():
    from pathlib import Path

    from beltlab.experiments.runs import summary
    path = Path(__file__).parents[1] / "experiments" / "configs" / "two-drive.toml"
    cfg = config.load(path, {"t_end": 3.0, "elements": 100})
    assert [u.node for u in cfg.drives] == [0, 50] and cfg.drive.mode == "controlled"
    ds = run.simulate(cfg, progress=False)
    assert ds.drive_force.dims == ("time", "drive") and ds.slip_margin.sizes["drive"] == 2
    # 3 s of a start: not settled, so the drive forces are not called steady
    text = summary.format_summary(ds)
    assert "drive forces, last 1.5 s" in text and "steady drive forces" not in text


def test_a_motor_too_weak_to_start_is_warned_about():
    text = small_config(**SHORT).replace("start_time = 10.0\n", "").replace(
        'profile = "harrison"', 'mode = "torque"\ntorque_curve = [[0, 1.0], [1500, 0.0]]\ngear_ratio = 20.0\n'
        'pulley_radius = 0.5')
    with pytest.warns(UserWarning, match="may not start"):
        build(config.loads(text))


def test_a_drive_off_the_nodes_is_placed_with_a_warning():
    with pytest.warns(UserWarning, match=r"drive\[1\].position = 965 m is placed on node 19"):
        cfg = controlled("kp = 2.0e5\nki = 5.0e4", "\n[[drive]]\nposition = 965.0\n")
    assert cfg.drives[1].node == 19


COUPLING = 'mode = "coupling"\nnominal_force = 2.0e5\nslip = 0.03\nstart_factor = 1.6'


@pytest.mark.parametrize("drive", ["controlled", "coupling", "torque", "two-drive",
                                   "coupling held, power off", "coast held"])
def test_a_controller_asked_for_its_force_alone_gives_the_same_force(drive):
    """``tangents=False`` (what a sample asks for) changes nothing in the force of any drive kind,
    alone (a holdback too), or switched off and summed with a holdback."""
    from importlib import resources

    configs = resources.files("beltlab.experiments.configs")
    dt1307 = configs.joinpath("dt1307.toml").read_text()
    unprofiled = "\n".join(ln for ln in dt1307.splitlines() if not ln.startswith(("start_time", "profile")))
    text = {
        "controlled": dt1307.replace('mode = "velocity"', 'mode = "controlled"\nkp = 1.0e6\nki = 5.0e5'),
        "coupling": dt1307.replace('mode = "velocity"', COUPLING),
        "torque": unprofiled.replace('mode = "velocity"', 'mode = "torque"\ngear_ratio = 20.0\n'
                                     'torque_curve = [[0, 9000.0], [1480, 0.0]]\npulley_radius = 0.6'),
        "two-drive": configs.joinpath("two-drive.toml").read_text(),
        "coupling held, power off": dt1307.replace('mode = "velocity"',
                                                   COUPLING + "\npower_off = 5.0\nholdback = true"),
        "coast held": unprofiled.replace('mode = "velocity"', 'mode = "coast"\nholdback = true'),
    }[drive]
    ring = build(config.loads(text, overrides={"elements": 100})).ring
    asked = []

    def spy(t, x, v, tangents=True):
        asked.append(tangents)
        return ring.controller(t, x, v, tangents)
    spied = dataclasses.replace(ring, controller=spy)
    rng = np.random.default_rng(3)
    for t in (0.5, 8.0, 40.0):
        x, v = rng.normal(size=ring.n) * 0.1, rng.normal(size=ring.n) * 0.5 + np.sign(t - 8.0)
        full = ring.controller(t, x, v)
        alone = ring.controller(t, x, v, tangents=False)
        np.testing.assert_array_equal(alone[0], full[0])
        assert alone[1:] == (None, None) and full[2] is not None
        asked.clear()
        np.testing.assert_array_equal(spied.controller_force(t, x, v), full[0])
        assert asked == [False]  # the ring asks for the force alone


@pytest.mark.parametrize("mode", ["controlled", "coupling"])
def test_a_holdback_is_inert_on_a_start_that_never_runs_back(mode):
    # A one-way clutch exerts nothing forwards: a start through breakaway (once a Newton failure,
    # where the clutch's force fell just forwards of rest) runs, and equals the start without it.
    from importlib import resources

    dt1307 = resources.files("beltlab.experiments.configs").joinpath("dt1307.toml").read_text()
    drive = {"controlled": 'mode = "controlled"\nkp = 1.0e6\nki = 5.0e5', "coupling": COUPLING}[mode]
    t_end = 15.0 if mode == "controlled" else 40.0  # the coupling breaks away later
    runs = [run.simulate(config.loads(dt1307.replace('mode = "velocity"', drive + held),
                                      overrides={"elements": 80, "t_end": t_end}), progress=False)
            for held in ("", "\nholdback = true")]
    assert float(runs[0].velocity.isel(node=0).min()) >= 0.0  # it never runs back
    assert float(runs[0].velocity.isel(node=0).max()) > 0.1  # and it has broken away
    assert np.abs(runs[1].tension - runs[0].tension).max() <= 1e-9 * float(runs[0].tension.max())
