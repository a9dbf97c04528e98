"""Indentation rolling resistance (derive/indentation.py) against independent references.

References: the law's symbolic E(s) and G(t) (derive.material); a column marched through the
contact with the law's own lambdified element kernels (scipy Radau, not the closed form); the
Kelvin–Voigt contact in closed form; the small-loss three-parameter result derived here with
sympy (cf. May, Morris & Atack 1959, J. Appl. Phys. 30, and Jonkers 1980 for the same model);
the viscous-bed limit; the constant-loss scaling F ∝ W^(4/3) h^(1/3) E^(−1/3) D^(−2/3)
(Jonkers 1980; Lodewijks 1995); WLF as a speed shift; the config errors of parse_cover.
"""

import functools
import time

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from beltlab.derive.indentation import Cover, resistance, solve, spectrum
from beltlab.derive.kernels import lambdified
from beltlab.derive.material import material_functions, modulus, s_, t_
from beltlab.experiments.errors import ConfigError
from beltlab.experiments.runs.output import open_dataset
from beltlab.experiments.scenario.cover import parse_cover
from beltlab.rheology import make_law, prony

D, B, W, H = 0.133, 0.465, 1000.0, 0.005  # roll diameter, contact width, load, cover thickness
R = D / 2

LAWS = {
    "zener": ("zener", {"EA": 8e6, "EA1": 4e6, "eta1": 4e3}),
    "prony3": ("prony", {"EA_inf": 6e6, "EA": [2e6, 2e6, 2e6], "eta": [2e2, 2e3, 2e4]}),
    "burgers": ("burgers", {"EA1": 1.2e7, "eta1": 1.2e8, "EA2": 2.4e7, "eta2": 2.4e4}),
    "nordell4": ("nordell4", {"K1": 8e6, "eta1": 1e2, "K2": 4e6, "eta2": 4e3}),
    "maxwell": ("maxwell", {"EA": 1e7, "eta": 1e5}),
}


@functools.cache  # one instance per key: make_law("prony", ...) makes a new class each call
def law(key):
    name, values = LAWS[key]
    return make_law(name, values)


def _numeric(expr, lw):
    syms = type(lw).symbols()
    return expr.subs({getattr(syms, k): v for k, v in lw.values.items()})


@pytest.mark.parametrize("key", sorted(LAWS))
def test_spectrum_is_the_symbolic_modulus(key):
    """The numeric spectrum reproduces derive.material's E(s) (and so E∞, η and the arms)."""
    lw = law(key)
    E = sp.lambdify(s_, _numeric(modulus(type(lw)), lw), "numpy")
    s = np.array([1e-3, 1.0, 3e2, 1e4, 1e7]) * (1 + 0.5j)
    assert np.allclose(spectrum(lw).modulus(s), E(s), rtol=1e-10, atol=0)


@pytest.mark.parametrize("key", ["zener", "maxwell"])
def test_spectrum_relaxation_is_the_symbolic_one(key):
    lw = law(key)
    G = sp.lambdify(t_, _numeric(material_functions(type(lw)).relaxation, lw), "numpy")
    t = np.array([1e-5, 1e-4, 1e-3, 1e-2, 0.3])
    assert np.allclose(spectrum(lw).relaxation(t), G(t), rtol=1e-12)


def test_elastic_limits_give_zero_resistance():
    # zero viscosity (Kelvin–Voigt with eta = 0) and v = 0 for a law with a static modulus
    v = np.array([0.0, 0.5, 5.0])
    F = resistance(Cover(make_law("voigt", {"EA": 8e6, "eta": 0.0}), H), D, W, B, v)
    assert F[0] == 0 and np.all(np.abs(F) < 1e-15 * W)  # rounding of the symmetric pressure's moment
    zener = Cover(law("zener"), H)
    assert resistance(zener, D, W, B, [0.0])[0] == 0.0
    # the slow limit: the arm acts as a dashpot E1 τ, so F/W → E1 τ v/(E∞ R) (Kelvin–Voigt small loss)
    for v in (1e-4, 1e-3):
        f = resistance(zener, D, W, B, [v])[0] / W
        assert f == pytest.approx(4e6 * 1e-3 * v / (8e6 * R), rel=2e-3)


@functools.cache
def _kernels(cls):
    return lambdified(cls)


def _march(lw, contact, k=0):
    """The column through the contact with the law's lambdified kernels: load, resistance, σ(b)
    and the energy it loses (dashpot work in contact + all it stores at lift-off)."""
    kern = _kernels(type(lw))
    nq = len(type(lw).internal)
    p = list(lw.values.values())
    a, b, v = contact.front[k], contact.rear[k], contact.speed[k]
    h = contact.thickness

    def state(x, q):
        eps, deps = (a * a - x * x) / (2 * R * h), -x / (R * h)
        base = (eps, v * deps, *q)
        C = np.array(kern.damping(*base, *[0.0] * nq, 1.0, *p), float).reshape(nq + 1, nq + 1)
        f0 = np.array(kern.forces(*base, *[0.0] * nq, 1.0, *p), float)
        qd = np.linalg.solve(C[1:, 1:], -f0[1:])
        args = (*base, *qd, 1.0, *p)
        return float(kern.forces(*args)[0]), float(kern.power(*args)), float(kern.potential(*args)), qd

    def rhs(x, y):
        sig, power, _, qd = state(x, y[:nq])
        return np.concatenate([qd / v, [sig, sig * x, power / v]])

    eps0, p0 = a * a / (2 * R * h), W / (B * a)  # sizes of strain and pressure, for atol
    atol = 1e-14 * np.array([eps0] * nq + [p0 * a, p0 * a * a, p0 * eps0])
    y = np.zeros(nq + 3)
    for span in ((-a, 0.0), (0.0, b)):  # stopping at x = 0 gives the pressure under the lowest point
        sol = solve_ivp(rhs, span, y, method="Radau", rtol=1e-11, atol=atol)
        assert sol.success, sol.message
        y = sol.y[:, -1]
        if span[1] == 0.0:
            sig_0 = state(0.0, y[:nq])[0]
    sig_b, _, stored, _ = state(b, y[:nq])
    return {"load": B * y[nq], "force": -B * y[nq + 1] / R, "energy": B * h * (y[nq + 2] + stored),
            "sigma_b": sig_b, "sigma_0": sig_0}


@pytest.mark.parametrize("key, v", [("zener", 0.5), ("zener", 5.0), ("prony3", 5.0), ("burgers", 0.5),
                                    ("burgers", 5.0), ("nordell4", 0.5)])
def test_solver_agrees_with_a_marched_column(key, v):
    lw = law(key)
    c = solve(Cover(lw, H), D, W, B, [v])
    m = _march(lw, c)
    scale = W / (B * c.front[0])  # a mean contact pressure
    assert m["load"] == pytest.approx(W, rel=1e-9)
    assert abs(m["sigma_b"]) < 1e-9 * scale  # the column leaves the roll stress-free at b
    assert c.pressure([0.0])[0] == pytest.approx(m["sigma_0"], rel=1e-9)
    assert m["force"] == pytest.approx(c.resistance[0], rel=1e-9)
    # energy balance per roll: F·1 m = what the columns passing in 1 m dissipate
    assert m["energy"] == pytest.approx(c.resistance[0], rel=1e-9)
    assert c.dissipation[0] == pytest.approx(c.resistance[0], rel=1e-12)
    assert c.pressure([-c.front[0] - 1e-6, c.rear[0] + 1e-6]).tolist() == [0.0, 0.0]


def test_kelvin_voigt_closed_form():
    """σ = (E (a² − x²)/2 − η v x)/(R h); the rear point solves σ(b) = 0: b = √(κ² + a²) − κ, κ = ηv/E."""
    E, eta = 8e6, 2e3
    cover = Cover(make_law("voigt", {"EA": E, "eta": eta}), H)
    for v in (0.1, 1.0, 5.0, 20.0):
        kap = eta * v / E

        def rear(a, kap=kap):
            return np.sqrt(kap**2 + a**2) - kap

        def excess(a, v=v):  # load carried at half-length a, minus W
            b = rear(a)
            return B / (R * H) * (E * (a * a * (a + b) / 2 - (a**3 + b**3) / 6)
                                  - eta * v * (b * b - a * a) / 2) - W

        a = brentq(excess, 1e-5, 0.05, xtol=1e-16, rtol=1e-15)
        b = rear(a)
        F = -B / (R * R * H) * (E * (a * a * (b * b - a * a) / 4 - (b**4 - a**4) / 8)
                                - eta * v * (b**3 + a**3) / 3)
        c = solve(cover, D, W, B, [v])
        assert c.front[0] == pytest.approx(a, rel=1e-11)
        assert c.rear[0] == pytest.approx(b, rel=1e-11)
        assert c.resistance[0] == pytest.approx(F, rel=1e-10)


def _small_loss_zener():
    """F/W to first order in E1/E∞ for the three-parameter bed, derived here: the arm's stress on
    the elastic contact's strain history, its horizontal resultant over the elastic load."""
    x, xi, a, L, Rs, h, E1, Einf = sp.symbols("x xi a L R h E1 E_inf", positive=True)
    sig1 = sp.integrate(E1 * sp.exp(-(x - xi) / L) * (-xi / (Rs * h)), (xi, -a, x))
    F1 = -sp.integrate(sp.expand(sig1 * x), (x, -a, a)) / Rs
    W0 = 2 * Einf * a**3 / (3 * Rs * h)
    return sp.lambdify((a, L, Rs, E1, Einf), sp.simplify(F1 / W0), "numpy")


def test_zener_small_loss_closed_form():
    ratio = _small_loss_zener()  # = (a/R)(E1/E∞) g(vτ/a)
    Einf, E1 = 8e6, 8e6 * 1e-4
    a0 = (3 * W * R * H / (2 * Einf * B)) ** (1 / 3)
    for lam in (0.1, 0.3, 1.0, 3.0):
        tau = 1e-3
        v = lam * a0 / tau
        zener = Cover(make_law("zener", {"EA": Einf, "EA1": E1, "eta1": E1 * tau}), H)
        f = resistance(zener, D, W, B, [v])[0] / W
        assert f == pytest.approx(float(ratio(a0, v * tau, R, E1, Einf)), rel=3e-4)


def test_viscous_bed_limit_without_static_stiffness():
    """Maxwell at vτ ≪ a is a dashpot bed: σ = −η v x/(R h) on [−a, 0], so a = √(2RhW/(Bηv)),
    F/W = 2a/(3R); the indentation grows without bound as v → 0 and v = 0 is refused."""
    E, tau, v = 1e10, 1.0, 1e-6  # vτ/a = 2.6e-4: the corrections are of that order
    cover = Cover(make_law("maxwell", {"EA": E, "eta": E * tau}), H)
    c = solve(cover, D, 100.0, B, [v])
    a = np.sqrt(2 * R * H * 100.0 / (B * E * tau * v))
    assert c.front[0] == pytest.approx(a, rel=2e-3)
    assert c.resistance[0] / 100.0 == pytest.approx(2 * a / (3 * R), rel=2e-3)
    assert c.rear[0] < 1e-3 * c.front[0]
    with pytest.raises(ValueError, match="no static stiffness"):
        resistance(cover, D, 100.0, B, [0.0, 1.0])
    burgers = Cover(law("burgers"), H)
    a_slow = solve(burgers, D, W, B, [0.01, 0.001]).front
    assert a_slow[1] > a_slow[0]
    with pytest.raises(ValueError, match="deeper than the cover|shallower than the cover"):
        resistance(burgers, D, W, B, [1e-7])


def test_small_loss_scaling_exponents():
    """A near-constant-loss Prony bed (arms of equal modulus, half a decade apart): F ∝ W^(4/3)
    h^(1/3) E^(−1/3) D^(−2/3).  Exponents fitted over a factor 4-16 in each variable (measured:
    within 0.06 %)."""
    n, Einf, c = 12, 1e7, 1e4  # tan δ ≈ 1.4e-3, flat (ripple ~0.1 %) well inside ω = 1 … 3e5 rad/s
    taus = 10.0 ** (-5.5 + 0.5 * np.arange(n))
    law_class = prony(n)  # one class: its spectrum is derived once

    def cover(scale=1.0, h=H):
        values = {"EA_inf": Einf * scale}
        for k in range(n):
            values[f"EA_{k + 1}"], values[f"eta_{k + 1}"] = c * scale, c * scale * taus[k]
        return Cover(law_class(**values), h)

    def slope(xs, fs):
        return np.polyfit(np.log(xs), np.log(fs), 1)[0]

    Ws = np.array([250.0, 500, 1000, 2000, 4000])
    hs = np.array([0.0025, 0.005, 0.01, 0.02])
    Es = np.array([0.5, 1.0, 2.0, 4.0])
    Ds = np.array([0.089, 0.133, 0.194, 0.356])
    got = {
        "W": slope(Ws, [resistance(cover(), D, w, B, [1.0])[0] for w in Ws]),
        "h": slope(hs, [resistance(cover(h=h), D, W, B, [1.0])[0] for h in hs]),
        "E": slope(Es, [resistance(cover(e), D, W, B, [1.0])[0] for e in Es]),
        "D": slope(Ds, [resistance(cover(), d, W, B, [1.0])[0] for d in Ds]),
    }
    want = {"W": 4 / 3, "h": 1 / 3, "E": -1 / 3, "D": -2 / 3}
    for k in want:
        assert got[k] == pytest.approx(want[k], rel=0.01), (k, got[k])


def test_wlf_temperature_is_a_speed_shift():
    wlf = (8.86, 101.6, 20.0)
    v = np.linspace(0.1, 7.5, 12)
    for T in (-20.0, 0.0, 40.0):
        aT = 10 ** (-8.86 * (T - 20) / (101.6 + T - 20))
        warm = Cover(law("zener"), H, wlf, T)
        assert warm.shift() == pytest.approx(aT, rel=1e-14)
        ref = resistance(Cover(law("zener"), H, wlf), D, W, B, v * aT)
        assert np.allclose(resistance(warm, D, W, B, v), ref, rtol=1e-9)
        # the same as a law whose relaxation time is a_T times longer, at T_ref
        shifted = make_law("zener", {"EA": 8e6, "EA1": 4e6, "eta1": 4e3 * aT})
        assert np.allclose(resistance(warm, D, W, B, v), resistance(Cover(shifted, H), D, W, B, v), rtol=1e-9)


def test_forty_speeds_well_under_a_second():
    v = np.linspace(0.0, 7.5, 40)
    for key in ("zener", "prony3", "nordell4"):
        cover = Cover(law(key), H)
        resistance(cover, D, W, B, v)  # first call loads the kernels
        t = time.perf_counter()
        F = resistance(cover, D, W, B, v)
        assert time.perf_counter() - t < 0.5
        assert F.shape == (40,) and np.all(np.isfinite(F)) and np.all(F[1:] > 0)


def test_bad_geometry_is_refused():
    cover = Cover(law("zener"), H)
    for args in ((0.0, W, B, [1.0]), (D, W, -1.0, [1.0]), (D, -5.0, B, [1.0]), (D, W, B, [-1.0, 1.0]),
                 (D, W, B, [np.nan]), (D, True, B, [1.0])):
        with pytest.raises(ValueError):
            resistance(cover, *args)
    numpy_scalars = resistance(cover, np.float64(D), np.int64(1000), np.float32(0.5), 1.0)  # a 0-d array
    assert numpy_scalars.shape == () and numpy_scalars == resistance(cover, D, 1000.0, 0.5, [1.0])[0]
    with pytest.raises(ValueError):
        Cover(law("zener"), -0.005)
    with pytest.raises(ValueError):
        Cover(law("zener"), H, None, 10.0)


GOOD = {"law": "zener", "thickness": 0.005, "parameters": {"EA": 8e6, "EA1": 4e6, "eta1": 4e3},
        "C1": 8.86, "C2": 101.6, "T_ref": 20.0, "temperature": 0.0}


def test_parse_cover_good():
    c = parse_cover(dict(GOOD), "t.toml")
    assert c.thickness == 0.005 and c.wlf == (8.86, 101.6, 20.0) and c.temperature == 0.0
    assert c.law.values == {"EA": 8e6, "EA1": 4e6, "eta1": 4e3}
    bare = parse_cover({k: GOOD[k] for k in ("law", "thickness", "parameters")}, "t.toml")
    assert bare.wlf is None and bare.shift() == 1.0


@pytest.mark.parametrize("change, key", [
    ({"thickness": -0.005}, "belt.cover.thickness"),
    ({"thickness": None}, "belt.cover.thickness"),
    ({"law": "nope"}, "belt.cover.law"),
    ({"law": None}, "belt.cover.law"),
    ({"parameters": None}, "belt.cover.parameters"),
    ({"parameters": {}}, "belt.cover.parameters"),
    ({"parameters": {"EA": 8e6, "EA1": -4e6, "eta1": 4e3}}, "belt.cover.parameters.EA1"),
    ({"parameters": {"EA": 8e6, "EA1": 4e6}}, "belt.cover.parameters.eta1"),
    ({"C2": None}, "belt.cover.C2"),
    ({"C1": None, "C2": None, "T_ref": None}, "belt.cover.temperature"),
    ({"C2": -5.0}, "belt.cover.C2"),
    ({"temperature": -90.0}, "belt.cover.temperature"),
    ({"thicknes": 0.005}, "belt.cover.thicknes"),
    ({"law": "voigt-sag", "parameters": {"EA": 1e7, "eta": 1.0, "w": 100.0, "a": 1.0, "eta_s": 1.0}},
     "belt.cover.law"),  # nonlinear: no relaxation spectrum
])
def test_parse_cover_errors(change, key):
    table = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    with pytest.raises(ConfigError) as e:
        parse_cover(table, "t.toml")
    assert e.value.key == key
    assert "\n" not in str(e.value) and str(e.value).startswith(f"t.toml: {key} = ")


COVERS = """
[conditions]
diameter = {diameter}
width = 0.465
loads = [1000.0]
speeds = {speeds}
temperatures = [20.0]
design_speed = 2.0

[cover.zener]
law = "zener"
thickness = {thickness}
C1 = 8.86
C2 = 101.6
T_ref = 20.0
{parameters}
"""
PARAMS = "[cover.zener.parameters]\nEA = 8.0e6\nEA1 = 4.0e6\neta1 = 4.0e3"


def _covers(tmp_path, diameter=0.133, speeds="[0.0, 0.5, 1.0, 2.0, 3.0]", thickness=0.005,
            parameters=PARAMS):
    path = tmp_path / "covers.toml"
    path.write_text(COVERS.format(diameter=diameter, speeds=speeds, thickness=thickness,
                                  parameters=parameters))
    return path


def test_cli_resistance_writes_dataset_table_and_figures(tmp_path, capsys):

    from beltlab.experiments.interface.cli import main

    out = tmp_path / "out"
    assert main(["resistance", str(_covers(tmp_path)), "--laws", "zener", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    # one load and one temperature: the speed figure only
    assert names == ["resistance.csv", "resistance.nc", "resistance_speed.pdf", "resistance_speed.png"]
    with open_dataset(out / "resistance.nc") as ds:
        for name, var in {**ds.coords, **ds.data_vars}.items():
            assert var.attrs.get("units") and var.attrs.get("long_name"), name
        F = ds.resistance.sel(law="zener", temperature=20.0, load=1000.0).values
        want = resistance(Cover(law("zener"), H, (8.86, 101.6, 20.0), 20.0), D, 1000.0, B, ds.speed.values)
        assert np.allclose(F, want, rtol=1e-12)
        assert np.allclose(ds.friction_factor, ds.resistance / ds["load"])
    assert "zener" in capsys.readouterr().out
    again = ["resistance", str(_covers(tmp_path)), "--laws", "zener", "--out", str(out)]
    assert main(again) == 2  # exists, and no --force


@pytest.mark.parametrize("change, key", [
    ({"thickness": -0.005}, "cover.zener.thickness"),
    ({"diameter": 0.0}, "conditions.diameter"),
    ({"parameters": ""}, "cover.zener.parameters"),
    ({"speeds": "[0.0, 2.0, 1.0]"}, "conditions.speeds"),
])
def test_cli_resistance_bad_input(tmp_path, capsys, change, key):
    from beltlab.experiments.interface.cli import main

    out = tmp_path / "out"
    assert main(["resistance", str(_covers(tmp_path, **change)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{key} = " in err
    assert not out.exists()


def test_cli_resistance_unknown_law(tmp_path, capsys):
    from beltlab.experiments.interface.cli import main

    args = ["resistance", str(_covers(tmp_path)), "--laws", "zener,nope", "--out", str(tmp_path / "o")]
    assert main(args) == 2
    assert "--laws" in capsys.readouterr().err
