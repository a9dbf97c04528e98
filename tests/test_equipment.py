"""Designers' equipment against independent calculations: winch and hydraulic take-ups, a
holdback on a loaded incline, a take-up locked during a stop, staggered brakes, load cases."""

import numpy as np
import pytest
from conftest import small_config
from test_config import test_bad_config

from beltlab.experiments.runs import run
from beltlab.experiments.runs.output import open_dataset
from beltlab.experiments.scenario import config, settings

G = 9.81
HEAD = 'kind = "{kind}"\nmass = 2000.0\nposition = 50.0\n{extra}'


def takeup_run(kind, extra, **changes):
    text = small_config(eta=2.0e7, t_end=40.0, takeup=HEAD.format(kind=kind, extra=extra), **changes)
    return run.simulate(config.loads(text), progress=False)


@pytest.mark.parametrize("kind,extra", [("winch", "tension = 40000.0\nspeed = 0.5"),
                                        ("hydraulic", "tension = 40000.0\ndamping = 5.0e4")])
def test_a_held_set_point_settles_there(kind, extra):
    ds = takeup_run(kind, extra)
    strand = ds.takeup_force.sel(time=slice(30, None)) / 2  # reeving 2
    assert float(strand.mean()) == pytest.approx(40000.0, rel=2e-3)
    assert float(ds.tension.isel(time=0).mean()) == pytest.approx(40000.0, rel=1e-9)  # the rest state


def test_an_on_off_winch_stays_within_its_band():
    ds = takeup_run("winch", "band = [36000.0, 44000.0]\nspeed = 0.5")
    strand = ds.takeup_force / 2
    # braked inside the band, running at its edges: a 2 t carriage adds M·ÿ/2 at most
    assert 36000.0 * 0.99 <= float(strand.min()) and float(strand.max()) <= 44000.0 * 1.01
    assert float(strand.max()) > 40500.0  # the start does push it towards the upper edge


def test_a_winch_never_moves_faster_than_its_speed():
    ds = takeup_run("winch", "tension = 40000.0\nspeed = 0.05")
    assert float(abs(ds.takeup_velocity).max()) <= 0.05 * 1.02


INCLINE = dict(eta=2.0e7, t_end=8.0, carry_res="friction = 0.02", return_res="friction = 0.02", load=150.0)


def incline(holdback: bool):
    text = small_config(**INCLINE).replace("[carry]", "[carry]\nlift = 40.0").replace(
        'profile = "harrison"', 'mode = "coast"' + ("\nholdback = true" if holdback else "")).replace(
        "start_time = 10.0\n", "")
    return config.loads(text)


def test_power_failure_on_a_loaded_incline_rolls_back_as_a_rigid_body():
    cfg = incline(holdback=False)
    ds = run.simulate(cfg, progress=False)
    conv = run.build(cfg)
    # by hand: the load's weight down the slope and the DIN resistance C·f·g·m of the moving mass
    L, q, H, f, V = 500.0, 150.0, 40.0, 0.02, 4.0
    moving = 2 * L * 40.0 + L * (20.0 + 10.0) + L * q  # belt, idlers, load (kg)
    down, R = q * G * H, f * G * moving
    M = conv.ring.mass.diagonal()[: conv.n].sum()  # every moving mass, drive inertia included
    t1 = V / ((down + R) / M)  # coming to rest
    x1 = V * t1 / 2
    t = ds.time.values
    back = (down - R) / M
    rigid = np.where(t <= t1, V * t - (down + R) / M * t**2 / 2, x1 - back * (t - t1) ** 2 / 2)
    x = ds.displacement.mean("node").values  # the belt's mean travel
    assert down > R and x[-1] < x1  # it does roll back
    assert x[-1] == pytest.approx(rigid[-1], abs=0.03 * x1)


def test_a_holdback_stops_the_rollback():
    ds = run.simulate(incline(holdback=True), progress=False)
    drive = ds.displacement.isel(node=0)
    travel = float(drive.max())
    assert float(ds.velocity.isel(node=0).min()) > -1e-3  # never faster back than 1 mm/s
    assert float(drive.isel(time=-1)) > travel - 2e-3  # and back by less than 2 mm in all


RC, RR = 8000.0, 4000.0  # strand resistances of the stops, N: at rest within 30 s


def stop_config(takeup_extra="", brakes="", **changes):
    text = small_config(**{"eta": 2.0e7, "t_end": 45.0, "carry_res": f"resistance = {RC}",
                           "return_res": f"resistance = {RR}",
                           "takeup": HEAD.format(kind="gravity", extra=takeup_extra), **changes})
    text = text.replace('profile = "harrison"', 'mode = "coast"').replace("start_time = 10.0\n", "")
    return config.loads(text + brakes)


def test_a_locked_takeup_holds_the_belt_length_through_a_stop():
    ds = run.simulate(stop_config("locked_during_stop = true", elements=100).replace(
        {"carry.idler_spacing": 1.5}), progress=False)
    # elastic belt, loop length held: at rest the tension is uniform, the loop's mean running
    # tension. By hand from the steady state's straight-line tensions, T_t at the take-up (50 m
    # after the drive, of L = 500 m): the mean is T_t - R_r·50/L + 3/4 R_r + 1/4 R_c
    T_t = 2000.0 * G / 2
    rest = T_t - RR * 50.0 / 500.0 + 0.75 * RR + 0.25 * RC
    final = ds.tension.isel(time=-1)
    assert float(abs(ds.takeup_displacement - ds.takeup_displacement[0]).max()) < 1e-3
    assert float(final.min()) == pytest.approx(rest, rel=0.01)
    assert float(final.max() - final.min()) < 0.01 * rest
    # the sag at rest, by hand: h/a = a·(m_belt + m_load)·g/(8·T) on the 1.5 m carry idlers;
    # the dataset's margin is (tension)/(tension for the 1 % limit) = h_limit / h
    sag = 1.5 * (40.0 + 60.0) * G / (8 * rest)
    assert float(ds.sag_margin.isel(time=-1)) == pytest.approx(0.01 / sag, rel=0.01)
    # a free carriage instead lets the belt relax to its own weight's tension
    free = run.simulate(stop_config(elements=100), progress=False)
    assert float(free.tension.isel(time=-1).mean()) == pytest.approx(T_t, rel=0.01)


def test_staggered_brakes_stop_where_the_rigid_body_does():
    brakes = ("\n[[brake]]\nposition = 0.0\nforce = 3000.0\ndelay = 1.0\n"
              "\n[[brake]]\nposition = 500.0\ntorque = 2000.0\nradius = 0.5\ndelay = 2.5\n")
    cfg = stop_config(brakes=brakes)
    ds = run.simulate(cfg, progress=False)
    M = run.build(cfg).ring.mass.diagonal()[: cfg.conveyor["elements"]].sum()
    # by hand: phases of constant deceleration (R, then R + B1, then R + B1 + B2)
    v, x, t = 4.0, 0.0, 0.0
    R = RC + RR
    for until, force in ((1.0, R), (2.5, R + 3000.0), (np.inf, R + 7000.0)):
        a = force / M
        dt = min(until - t, v / a)
        x, v, t = x + v * dt - a * dt**2 / 2, v - a * dt, t + dt
        if v <= 1e-12:
            break
    assert float(ds.displacement.mean("node").isel(time=-1)) == pytest.approx(x, rel=0.01)


def test_four_load_cases_from_one_config():
    base = config.loads(small_config(t_end=5.0))
    cases = {c: settings.load_case(base, c) for c in settings.CASES}
    assert cases["empty start"].carry.load == 0 and cases["loaded stop"].drive["mode"] == "coast"
    assert cases["loaded start"].drive["mode"] == base.drive["mode"]


TK = 'kind = "gravity"\nmass = 8000.0\nposition = 50.0'
BAD_EQUIPMENT = [
    ("winch without speed", (TK, TK.replace("gravity", "winch") + "\ntension = 1e4"), "takeup.speed"),
    ("winch tension and band",
     (TK, TK.replace("gravity", "winch") + "\ntension = 1e4\nband = [1, 2]\nspeed = 1"),
     "takeup.tension/band"),
    ("band upside down", (TK, TK.replace("gravity", "hydraulic") + "\nband = [5e4, 4e4]"), "takeup.band"),
    ("end stop without travel", (TK, TK + "\nend_stop = 1e6"), "takeup.end_stop"),
    ("friction on a winch", (TK, TK.replace("gravity", "winch") + "\ntension = 1e4\nspeed = 1\nfriction = 5"),
     "takeup.friction"),
    ("unknown take-up kind", (TK, TK.replace("gravity", "spring")), "takeup.kind"),
    ("brake outside a stop", ("[simulation]", "[[brake]]\nforce = 100.0\n\n[simulation]"), "[[brake]]"),
    ("power off on a prescribed pulley", ('profile = "harrison"', 'profile = "harrison"\npower_off = 5.0'),
     "drive.power_off"),
    ("holdback not boolean", ('profile = "harrison"', 'profile = "harrison"\nholdback = 1'),
     "drive.holdback"),
]


@pytest.mark.parametrize("name,change,key", BAD_EQUIPMENT, ids=[b[0] for b in BAD_EQUIPMENT])
def test_bad_equipment(tmp_path, capsys, name, change, key):
    test_bad_config(tmp_path, capsys, name, change, key)


def test_compare_cases_writes_the_four_side_by_side(tmp_path, write_config):
    from beltlab.experiments.interface.cli import main

    path = write_config(t_end=3.0)
    assert main(["compare", str(path), "--cases", "--out", str(tmp_path / "o")]) == 0

    with open_dataset(tmp_path / "o" / "cases.nc") as ds:
        assert list(ds.case.values) == list(settings.CASES)
        # the empty start carries less than the loaded one
        peaks = ds.peak_tension
        assert float(peaks.sel(case="empty start")) < float(peaks.sel(case="loaded start"))
    assert (tmp_path / "o" / "cases.md").read_text().count("\n|") == 5


def test_end_stops_hold_the_carriage_at_its_travel_limit():
    free = takeup_run("gravity", "")
    reach = float(free.takeup_displacement.max())
    limit, k = reach / 2, 1.0e7  # stops at half the free travel, 10 MN/m
    held = takeup_run("gravity", f"travel = {limit}\nend_stop = {k}")
    y = held.takeup_displacement
    # by energy, a carriage of mass M arriving at speed v and pushed on by at most its weight W
    # goes past the stop by at most d = W/k + sqrt((W/k)² + M v²/k): a few mm here
    W, M, v = 2000.0 * G, 2000.0, float(abs(held.takeup_velocity).max())
    d = W / k + np.sqrt((W / k) ** 2 + M * v**2 / k)
    assert limit < float(y.max()) <= limit + d
    assert float(held.takeup_overtravel.max()) == 1  # the flag still says it touched the stop


def test_a_power_failure_during_a_start_coasts_to_rest_as_a_rigid_body():
    # a PI-controlled start that loses power at 8 s, with a brake at the tail 1 s later
    text = small_config(eta=2.0e7, t_end=30.0, carry_res=f"resistance = {RC}",
                        return_res=f"resistance = {RR}")
    text = text.replace('profile = "harrison"', 'profile = "harrison"\nmode = "controlled"\nkp = 2.0e5\n'
                        'ki = 5.0e4\npower_off = 8.0')
    text += "\n[[brake]]\nposition = 500.0\nforce = 4000.0\ndelay = 1.0\n"
    cfg = config.loads(text)
    ds = run.simulate(cfg, progress=False)
    M = run.build(cfg).ring.mass.diagonal()[: cfg.conveyor["elements"]].sum()
    mean_x, mean_v = ds.displacement.mean("node"), ds.velocity.mean("node")
    v0, x0 = float(mean_v.interp(time=8.0)), float(mean_x.interp(time=8.0))
    # by hand from 8 s: R alone for 1 s, then R + B, to rest
    R, B = RC + RR, 4000.0
    v1 = v0 - R / M * 1.0
    x1 = v0 * 1.0 - R / M / 2
    rest = x0 + x1 + v1**2 * M / (2 * (R + B))
    assert float(ds.drive_force.sel(time=slice(8.05, None)).max()) == 0.0  # off after the failure
    assert float(mean_x.isel(time=-1)) == pytest.approx(rest, rel=0.01)
    assert abs(float(mean_v.isel(time=-1))) < 1e-3


def test_a_free_pulley_start_on_an_incline_rests_held_at_the_drive():
    # A torque drive's pulley is free, and at rest no resistance holds the belt: the rest state is
    # solved with the pulley held (by its brake or holdback), so the drive takes the load's whole
    # weight down the slope, q·g·H (the belt's own weight goes up the carry and down the return).
    torque = ('mode = "torque"\ngear_ratio = 20.0\npulley_radius = 0.5\nholdback = true\n'
              'torque_curve = [[0.0, 3000.0], [1500.0, 2000.0], [1550.0, 0.0]]')
    text = small_config(**{**INCLINE, "t_end": 1.0}).replace("[carry]", "[carry]\nlift = 40.0").replace(
        'profile = "harrison"', torque).replace("start_time = 10.0\n", "")
    ds = run.simulate(config.loads(text), progress=False)
    T = ds.tension.isel(time=0)  # at element centres, l/2 = 25 m from the pulley on each side,
    # where the carry's gradient (q + m)·g·H/L and the return's m·g·H/L take off q·g·H·(l/2)/L
    expected = 150.0 * G * 40.0 * (1 - 25.0 / 500.0)
    assert float(T.isel(element=-1) - T.isel(element=0)) == pytest.approx(expected, rel=1e-6)
    assert float(ds.velocity.isel(node=0).max()) > 0.0  # and the start then runs
