"""`beltlab fit`: parameters recovered from noisy data made by a known law, within their uncertainty."""

import numpy as np
import pytest

from beltlab.experiments.interface.cli import main
from beltlab.experiments.runs.output import open_dataset
from beltlab.experiments.studies import fitting as fit


def write(path, header, columns):
    rows = "\n".join(",".join(f"{v:.12g}" for v in r) for r in np.column_stack(columns))
    path.write_text(header + "\n" + rows + "\n")
    return path


def test_maxwell_from_a_noisy_relaxation_curve(tmp_path):
    EA, eta = 2e8, 6e8
    rng = np.random.default_rng(4)
    t = np.linspace(0, 15, 80)
    G = EA * np.exp(-t * EA / eta) * (1 + 0.01 * rng.normal(size=t.size))
    r = fit.fit("maxwell", write(tmp_path / "relax.csv", "t,G", [t, G]))
    for name, true in (("EA", EA), ("eta", eta)):
        v, s = r.values[r.names.index(name)], r.sigma[r.names.index(name)]
        assert abs(v - true) < 3 * s and s < 0.05 * true, (name, v, s)


def test_zener_from_noisy_dynamic_data(tmp_path):
    EA, EA1, eta1 = 2e8, 1e8, 5e7
    rng = np.random.default_rng(5)
    f = np.logspace(-2, 1, 30)
    s = 2j * np.pi * f
    E = EA + EA1 * eta1 * s / (EA1 + eta1 * s)
    noise = 1 + 0.01 * rng.normal(size=(2, f.size))
    path = write(tmp_path / "dma.csv", "f,E1,E2", [f, E.real * noise[0], E.imag * noise[1]])
    r = fit.fit("zener", path)
    for name, true in (("EA", EA), ("EA1", EA1), ("eta1", eta1)):
        v, sd = r.values[r.names.index(name)], r.sigma[r.names.index(name)]
        assert abs(v - true) < 3 * sd, (name, v, sd)
    assert r.residual < 0.02


def test_cli_fit_and_bad_data(tmp_path, capsys):
    t = np.linspace(0, 5, 20)
    path = write(tmp_path / "r.csv", "t,G", [t, 1e8 * np.exp(-t)])
    assert main(["fit", "maxwell", str(path), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "fit_maxwell.png").stat().st_size > 0
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n3,4\n5,6\n")
    assert main(["fit", "maxwell", str(bad)]) == 2
    assert "header" in capsys.readouterr().err
    with pytest.raises(Exception, match="arguments: law_name = 'hooke'"):
        fit.fit("hooke", path)  # from Python; the command line names LAW
    assert main(["fit", "hooke", str(path)]) == 2
    assert "command line: LAW = 'hooke'" in capsys.readouterr().err


def zener_dma(tmp_path):
    EA, EA1, eta1 = 2e8, 1e8, 5e7
    rng = np.random.default_rng(5)
    f = np.logspace(-2, 1, 30)
    s = 2j * np.pi * f
    E = EA + EA1 * eta1 * s / (EA1 + eta1 * s)
    noise = 1 + 0.01 * rng.normal(size=(2, f.size))
    columns = [f, E.real * noise[0], E.imag * noise[1]]
    return write(tmp_path / "dma.csv", "f,E1,E2", columns), columns


def test_a_parameter_the_data_cannot_identify_is_warned_about(tmp_path):
    """Voigt on Zener data: its loss modulus 2πfη cannot follow a relaxation peak, so η is left
    with a 1σ larger than itself."""
    path, _ = zener_dma(tmp_path)
    with pytest.warns(UserWarning, match="eta is not identified"):
        r = fit.fit("voigt", path)
    k = r.names.index("eta")
    assert r.sigma[k] > r.values[k] and r.unidentified() == ["eta"]
    assert "NOT IDENTIFIED" in fit.report(r)


def test_cli_fit_writes_parameters_sigma_covariance_and_data(tmp_path, capsys):

    path, (f, E1, E2) = zener_dma(tmp_path)
    assert main(["fit", "zener", str(path), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    # the TOML snippet is a valid config section with the printed values
    import tomllib
    snippet = tomllib.loads(out[out.index("[belt]"):out.index("wrote")])
    assert snippet["belt"]["law"] == "zener" and set(snippet["belt"]["parameters"]) == {"EA", "EA1", "eta1"}
    with open_dataset(tmp_path / "o" / "fit_zener.nc") as ds:
        assert list(ds.parameter.values) == ["EA", "EA1", "eta1"]
        assert snippet["belt"]["parameters"]["EA"] == pytest.approx(float(ds.value.sel(parameter="EA")),
                                                                    rel=1e-5)
        C = ds.covariance.values
        assert np.allclose(C, C.T) and np.allclose(np.sqrt(np.diag(C)), ds.sigma.values, rtol=1e-9)
        assert np.all(np.linalg.eigvalsh(C) > 0)
        np.testing.assert_allclose(ds.f.values, f, rtol=1e-11)  # the data as read from the CSV
        np.testing.assert_allclose(ds.E1.values, E1, rtol=1e-11)
        np.testing.assert_allclose(ds.E2.values, E2, rtol=1e-11)
        assert ds.identified.values.all() and "beltlab_version" in ds.attrs
    assert (tmp_path / "o" / "fit_zener.pdf").stat().st_size > 0


def test_fit_help_names_the_laws_and_the_csv_units(capsys):
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "zener" in text and "burgers" in text and "f in Hz" in text and "t in s" in text


def test_a_nonlinear_law_and_a_failed_fit_are_one_line(tmp_path, capsys):
    path, _ = zener_dma(tmp_path)
    assert main(["fit", "voigt-sag", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "LAW = 'voigt-sag': is nonlinear" in capsys.readouterr().err
    assert main(["fit", "zener", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o")]) == 2
    assert f"DATA = '{tmp_path / 'none.csv'}'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_an_arm_the_data_cannot_see_leaves_the_others_identified(tmp_path):
    """Nordell's four-parameter law on Zener relaxation data: its first arm's dashpot is not seen
    (η1 → ∞ makes K1 the equilibrium spring), the other three parameters are the Zener ones."""
    t = np.geomspace(0.01, 100.0, 40)
    path = write(tmp_path / "r.csv", "t,G", [t, 1e8 + 5e7 * np.exp(-t / 2.0)])
    with pytest.warns(UserWarning, match="eta1 is not identified"):
        r = fit.fit("nordell4", path)
    for name, true in (("K1", 1e8), ("K2", 5e7), ("eta2", 1e8)):
        k = r.names.index(name)
        assert r.values[k] == pytest.approx(true, rel=1e-6) and np.isfinite(r.sigma[k]), name
    assert "eta1" in r.unidentified() and len(r.unidentified()) == 1
    import tomllib

    snippet = fit.toml(r)  # the config snippet says so too, and stays valid TOML
    assert tomllib.loads(snippet)["belt"]["parameters"]["K2"] == pytest.approx(5e7, rel=1e-5)
    assert [ln for ln in snippet.splitlines() if "NOT IDENTIFIED" in ln] == [ln for ln in snippet.splitlines()
                                                                           if ln.startswith("eta1 =")]


def test_the_shipped_example_gives_back_the_law_that_made_it():
    # docs/examples/zener_dma.csv: Zener EA = 2e8, EA1 = 1e8, eta1 = 5e7 with 1 % noise (README)
    from pathlib import Path

    r = fit.fit("zener", Path(__file__).parents[1] / "docs" / "examples" / "zener_dma.csv")
    for name, true in (("EA", 2e8), ("EA1", 1e8), ("eta1", 5e7)):
        k = r.names.index(name)
        assert abs(r.values[k] - true) < 2 * r.sigma[k], name


def test_fewer_data_than_parameters_identify_nothing_beyond_the_data(tmp_path):
    # three points cannot fix prony's five parameters: at least two directions are unseen
    t = np.array([0.1, 1.0, 10.0])
    path = write(tmp_path / "r.csv", "t,G", [t, 1e8 + 5e7 * np.exp(-t / 2.0)])
    with pytest.warns(UserWarning, match="not identified"):
        r = fit.fit("prony", path)
    assert len(r.unidentified()) >= 2
