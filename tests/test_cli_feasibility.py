"""The command line gates on the verdict (exit 3, files still written) and switches a law with one word."""

import json

import pytest

from pinvsc.cli import main
from pinvsc.cli.exit_codes import EXIT_BAD_INPUT, EXIT_MISSED, HELP
from pinvsc.errors import ParameterWarning

QUICK = ["--maxiter", "3", "--horizon", "0.3", "--quiet", "--set", "optimize.basin_check=0"]


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ur5")
    out = folder / "ur5.toml"
    assert main(["init", "--urdf", "ur5", "--tool-frame", "tool0", "--drives", "auto", "-o", str(out)]) == 0
    return out


def _switched(ur5, tmp_path, law: str):
    """init's scenario with nothing changed but ``[controller] type``."""
    text = ur5.read_text()
    assert text.count('type = "vsc"') == 1
    path = tmp_path / f"{law}.toml"
    path.write_text(text.replace('type = "vsc"', f'type = "{law}"'))
    return path


@pytest.mark.parametrize("law, tuned", [("super-twisting", ["lam", "alpha", "beta"]), ("pd", ["kp", "kd"])])
def test_one_word_switches_the_law(ur5, tmp_path, law, tuned):
    scenario = _switched(ur5, tmp_path, law)
    with pytest.warns(ParameterWarning, match="gamma") as caught:
        rc = main(["optimize", str(scenario), *QUICK, "--out", str(tmp_path / "opt")])
    assert any("[optimize]" in str(w.message) for w in caught)  # init's gamma bound: the previous law's
    result = json.loads((tmp_path / "opt" / "optimum.json").read_text())
    assert result["x_names"] == tuned and result["controller"]["type"] != "VSC"
    assert rc == (0 if result["checks"]["verdict_meets_all"] else EXIT_MISSED)
    assert (tmp_path / "opt" / "tuned.toml").is_file()


def test_a_missed_verdict_exits_3_and_still_writes(ur5, tmp_path, capsys):
    rc = main(["optimize", str(ur5), *QUICK, "--demand", "1e-4", "--out", str(tmp_path / "opt")])
    assert rc == EXIT_MISSED == 3
    result = json.loads((tmp_path / "opt" / "optimum.json").read_text())
    assert result["status"] == 4 and result["success"] is False and "INFEASIBLE" in result["message"]
    assert (tmp_path / "opt" / "tuned.toml").is_file()
    assert "verdict: MISSES" in capsys.readouterr().out
    rc = main(["simulate", str(ur5), "--horizon", "0.3", "--set", "optimize.demand_mm=1e-4", "--out",
               str(tmp_path / "sim")])
    run = json.loads((tmp_path / "sim" / "metrics.json").read_text())["sat"]
    assert rc == 3 and run["verdict"]["meets_all"] is False


def test_a_met_verdict_exits_0(ur5, tmp_path):
    rc = main(["simulate", str(ur5), "--horizon", "0.3", "--set", "optimize.default_constraints=false",
               "--set", "optimize.demand_mm=1000", "--out", str(tmp_path / "sim")])
    assert rc == 0
    assert json.loads((tmp_path / "sim" / "metrics.json").read_text())["sat"]["verdict"]["meets_all"] is True


def test_bounds_by_name_and_bad_input_is_2(ur5, tmp_path):
    rc = main(["optimize", str(ur5), *QUICK, "--bounds", "lam=5,50", "--out", str(tmp_path / "a.json")])
    result = json.loads((tmp_path / "a.json").read_text())
    assert rc in (0, 3) and result["settings"]["bounds"]["lam"] == [5.0, 50.0]
    assert main(["optimize", str(ur5), *QUICK, "--bounds", "lam=5"]) == EXIT_BAD_INPUT == 2


def test_help_documents_the_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert HELP.splitlines()[0] in out and "3" in out and "infeasible" in out
