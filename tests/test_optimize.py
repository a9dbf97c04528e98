"""`beltlab optimize-start` on a small ring: the best is no worse than the default, and reproducible."""

import pytest

from beltlab.experiments.interface.cli import main
from beltlab.experiments.studies import optimize


def test_best_start_is_no_worse_than_the_default_and_reproduces(write_config):
    path = write_config(t_end=14.0)  # default: harrison, 10 s
    r = optimize.optimize(path, 10.0, points=2)
    assert r["best"]["peak_tension"] <= r["default"]["peak_tension"]
    assert r["best"]["peak_tension"] == min(x["peak_tension"] for x in r["rows"])
    best = {k: v for k, v in r["best"].items() if k != "peak_tension"}
    assert optimize.peak(path, best) == r["best"]["peak_tension"]  # an independent re-run
    assert {x["drive.profile"] for x in r["rows"]} == set(optimize.CANDIDATES)


def test_cli(tmp_path, write_config, capsys):
    path = write_config(t_end=12.0)
    assert main(["optimize-start", str(path), "--start-time", "10", "--points", "1",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "reduction of the peak" in out and (tmp_path / "optimize.csv").exists()


@pytest.mark.parametrize("jerk,ok", [(0.05, False), (1.0, True)])
def test_s_curve_jerk_must_reach_the_speed(write_config, jerk, ok):
    from beltlab.experiments.errors import ConfigError
    from beltlab.experiments.scenario import config
    text = write_config().read_text().replace('profile = "harrison"', f'profile = "s-curve"\njerk = {jerk}')
    if ok:
        assert config.loads(text).drive["jerk"] == jerk
    else:
        with pytest.raises(ConfigError, match="drive.jerk"):
            config.loads(text)
