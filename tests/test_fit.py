"""`beltlab fit`: parameters recovered from noisy data made by a known law, within their uncertainty."""

import numpy as np
import pytest

from experiments import fit
from experiments.cli import main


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
    with pytest.raises(Exception, match="LAW"):
        fit.fit("hooke", path)
