"""Where the optimum sits: pinvsc.landscape, and the paper arm's well-posed tuning problem."""

import concurrent.futures as cf

import numpy as np
import pytest

import pinvsc
from pinvsc.cli.parser import main
from pinvsc.errors import ChoiceError, ParameterError
from pinvsc.io import read_json
from pinvsc.analyses.gain_map import DEFAULT_GRID, Landscape, landscape
from pinvsc.tuning.search import optimize


def test_grid_point_equals_a_single_run(arm, ref):
    land = landscape(arm, ref, x_values=[10.0, 30.0, 60.0], y_values=[3.0, 5.0], switch="sat",
                     settings=arm.sim_settings.replace(horizon=0.3))
    assert land.metrics["ITAE"].shape == (3, 2) and land.metrics["energy_J"].shape == (3, 2)
    one = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=30.0, gamma=5.0, switch="sat"), record="metrics",
                          settings=arm.sim_settings.replace(horizon=0.3)).metrics()
    for key in ("ITAE", "ew_max_mm", "energy_J", "chattering_max_hz"):
        assert land.metrics[key][1, 1] == pytest.approx(one[key], rel=1e-12), key
    assert land.settings["sample_period"] == arm.sim_settings.sample_period


def test_chunks_through_an_executor_equal_one_call(arm, ref):
    kw = dict(x="lam", y="delta", x_values=[10.0, 40.0], y_values=[0.02, 0.05, 0.1], switch="sat", settings=arm.sim_settings.replace(horizon=0.2))
    whole = landscape(arm, ref, **kw)
    with cf.ThreadPoolExecutor(2) as ex:
        chunked = landscape(arm, ref, chunk=4, executor=ex, **kw)
    for key in whole.metrics:
        np.testing.assert_array_equal(whole.metrics[key], chunked.metrics[key])
    assert whole.fixed == {"gamma": 3.837, "k_sigma": 0.01, "lam_i": 0.0}
    back = Landscape.from_json(whole.to_json())
    np.testing.assert_array_equal(back.metrics["ITAE"], whole.metrics["ITAE"])


@pytest.mark.parametrize("kwargs, err, word", [
    ({"x": "kappa"}, ChoiceError, "'lam'"),
    ({"x": "gamma", "y": "gamma"}, ParameterError, "differ"),
    ({"x_values": [5.0]}, ParameterError, "lam"),
    ({"y_values": [1.0, -2.0]}, ParameterError, "gamma"),
    ({"switch": "tanh"}, ChoiceError, "'sat'"),
    ({"fixed": {"lam": 3.0}}, ChoiceError, "fixed gain"),
])
def test_bad_landscape_input(arm, ref, kwargs, err, word):
    with pytest.raises(err) as info:
        landscape(arm, ref, **kwargs)
    assert word in str(info.value)


# ----------------------------------------------- the paper arm's tuning problem
@pytest.fixture(scope="module")
def maps(arm, ref):
    """The ITAE maps of Tables 3 (sign) and 4 (sat) on the 14 x 10 grid of the issue's measurement."""
    return {sw: landscape(arm, ref, x_values=DEFAULT_GRID["lam"], y_values=DEFAULT_GRID["gamma"], switch=sw)
            for sw in ("sat", "sign")}


@pytest.fixture(scope="module")
def optima(arm, ref, maps):
    """Tool-space shared-gain ITAE optima, Nelder-Mead from the grid minimum (the box is the default)."""
    out = {}
    for sw, land in maps.items():
        lam, gamma = land.argmin("ITAE")
        out[sw] = optimize(arm, ref, pinvsc.VSC(lam=lam, gamma=gamma, switch=sw), criterion="ITAE", space="tool",
                           layout="shared", options={"maxiter": 40, "basin_check": 0, "progress": False},
                           default_constraints=False)  # the paper's unconstrained Tables 3-4
    return out


@pytest.mark.slow
@pytest.mark.parametrize("switch", ["sat", "sign"])
def test_tool_space_optimum_is_inside_the_box(maps, optima, switch):
    """The criterion no longer falls all the way to the search bounds (issue 7)."""
    assert not maps[switch].min_on_edge("ITAE")
    opt = optima[switch]
    assert opt.on_bounds == [], opt.message
    # the search improved on the grid's best point or kept it
    assert opt.fun <= float(np.min(maps[switch].metrics["ITAE"])) * (1 + 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("switch", ["sat", "sign"])
def test_step_convergence_at_the_optimum(arm, ref, optima, switch):
    """Halving the plant step at the tool-space optimum changes e_wmax and E by < 1 %."""
    ctl = optima[switch].controller
    coarse = pinvsc.simulate(arm, ref, ctl, record="metrics").metrics()
    fine = pinvsc.simulate(arm, ref, ctl, record="metrics",
                           settings=arm.sim_settings.replace(substeps=2 * arm.sim_settings.substeps)).metrics()
    for key in ("ew_max_mm", "energy_J"):
        assert abs(fine[key] - coarse[key]) < 0.01 * abs(fine[key]), (key, coarse[key], fine[key])


def test_cli_landscape_writes_maps(tmp_path, capsys):
    out = tmp_path / "maps"
    assert main(["landscape", "--switch", "sat", "--lam", "10:40:3", "--gamma", "3,5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "smallest ITAE" in printed
    data = read_json(out / "landscape_sat.json")
    assert np.asarray(data["metrics"]["ITAE"]).shape == (3, 2)
    assert (out / "landscape_sat.png").stat().st_size > 10_000
    assert main(["landscape", "--lam", "1:2"]) == 2


# --------------------------------------------- the default grid of a scenario
def test_default_grid_spans_the_bounds():
    from pinvsc.analyses.gain_map import default_grid

    np.testing.assert_allclose(default_grid("lam", {"lam": (2.0, 800.0)}), np.geomspace(2.0, 800.0, 14))
    assert default_grid("gamma", {"lam": (2.0, 800.0)}).tolist() == DEFAULT_GRID["gamma"].tolist()
    np.testing.assert_allclose(default_grid("gamma", {"gamma": [0.5, 24.0]}), np.geomspace(0.5, 24.0, 10))
    with pytest.raises(ParameterError, match=r"\[optimize\] bounds.gamma = \(0.0, 24.0\): a log grid .* 0 < lo < hi"):
        default_grid("gamma", {"gamma": (0.0, 24.0)}, "[optimize] bounds")


def test_landscape_default_grid_from_bounds(arm, ref):
    land = landscape(arm, ref, y_values=[3.0, 5.0], bounds={"lam": (10.0, 40.0)},
                     settings=arm.sim_settings.replace(horizon=0.1))
    np.testing.assert_allclose(land.x, np.geomspace(10.0, 40.0, 14))


def test_cli_landscape_grid_is_the_scenarios_bounds(tmp_path, capsys):
    from pinvsc.cli.parser import build_parser
    from pinvsc.cli.commands import landscape_grids
    from pinvsc.cli.setup import scenario_from_args
    from pinvsc.scenario.schema import bundled_scenario

    text = bundled_scenario().read_text()
    old = "bounds = { lam = [1.0, 200.0], gamma = [0.2, 12.0] }"
    assert old in text
    path = tmp_path / "mine.toml"
    path.write_text(text.replace(old, "bounds = { lam = [2.0, 800.0], gamma = [0.5, 24.0] }"))

    def grids(*argv):
        args = build_parser().parse_args(["landscape", *argv])
        return landscape_grids(args, scenario_from_args(args))

    xs, ys = grids(str(path))
    np.testing.assert_allclose(xs, np.geomspace(2.0, 800.0, 14))
    np.testing.assert_allclose(ys, np.geomspace(0.5, 24.0, 10))
    xs, ys = grids(str(path), "--lam", "10:40:3")  # a grid given wins
    np.testing.assert_allclose(xs, np.geomspace(10.0, 40.0, 3))
    # the paper scenario keeps the paper arm's box, not its search bounds (1-200, 0.2-12)
    xs, ys = grids()
    assert xs.tolist() == DEFAULT_GRID["lam"].tolist() and ys.tolist() == DEFAULT_GRID["gamma"].tolist()
    path.write_text(text.replace(old, "bounds = { lam = [0.0, 200.0] }"))
    assert main(["landscape", str(path), "--out", str(tmp_path / "maps")]) == 2
    assert "[optimize] bounds.lam = (0.0, 200.0): a log grid" in capsys.readouterr().err


@pytest.mark.slow
def test_a_registered_criterion_is_mapped_in_process_workers(arm, ref, tmp_path, monkeypatch):
    # landscape carries the criteria registered here to its workers (as optimize_many does): the
    # worker imports the criterion's module by name, and the map holds it like the paper's four
    import importlib
    import sys

    from pinvsc.sim.integrals import register_criterion, unregister_criterion

    (tmp_path / "peak_criterion_mod.py").write_text("import numpy as np\n\n\ndef peak(err, t):\n"
                                                    "    return np.max(np.abs(err), axis=-1)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}:{__import__('os').environ.get('PYTHONPATH', '')}")
    register_criterion("PEAKL", importlib.import_module("peak_criterion_mod").peak)
    kw = dict(x="lam", y="gamma", x_values=[10.0, 20.0], y_values=[3.0, 4.0], switch="sat",
              settings=arm.sim_settings.replace(horizon=0.2))
    try:
        local = landscape(arm, ref, **kw)
        spawn = __import__("multiprocessing").get_context("spawn")  # a fresh worker: nothing inherited
        with cf.ProcessPoolExecutor(2, mp_context=spawn) as ex:
            pooled = landscape(arm, ref, chunk=2, executor=ex, **kw)
    finally:
        unregister_criterion("PEAKL")
        sys.modules.pop("peak_criterion_mod", None)
    assert local.metrics["PEAKL"].shape == (2, 2) and np.all(local.metrics["PEAKL"] > 0)
    np.testing.assert_array_equal(pooled.metrics["PEAKL"], local.metrics["PEAKL"])


def test_a_metric_the_map_does_not_keep_is_a_choice_error(arm, ref):
    """``land.argmin("MSE")`` was a KeyError after the whole grid had run: now the kept metrics are listed."""
    land = landscape(arm, ref, x_values=[10.0, 30.0], y_values=[3.0, 5.0], switch="sat",
                     settings=arm.sim_settings.replace(horizon=0.05))
    for call in (land.argmin, land.min_on_edge, land.plot):
        with pytest.raises(ChoiceError, match=r"metric='MSE' is not valid; valid choices: .*'ITAE'"):
            call("MSE")
