"""Work on a Dask cluster: pinvsc.tuning.parallel.dask_executor on a LocalCluster gives the
same optimisations and landscape as this machine, and a clear error where no
scheduler answers."""

import json
import time
from dataclasses import replace

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import ClusterError, ParameterError, PinvscError
from pinvsc.analyses.gain_map import landscape
from pinvsc.tuning.parallel import dask_executor, optimize_many

pytestmark = pytest.mark.slow  # the module's runs take seconds each: `pytest -m "not slow"` skips them

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


@pytest.fixture(scope="module")
def paper():
    arm = pinvsc.load_paper_arm()
    return arm, pinvsc.paper_reference(arm)


def test_optimisations_on_the_cluster_equal_local(cluster, paper):
    arm, ref = paper
    tasks = [dict(arm=arm, ref=ref, criterion=c, layout="shared", options={"maxiter": 4, "basin_check": 0},
                  settings=replace(arm.sim_settings, horizon=0.3)) for c in ("ITAE", "IAE")]
    seen = []
    with dask_executor(cluster.scheduler_address) as ex:
        remote = optimize_many(tasks, executor=ex, progress=False, on_result=lambda i, r: seen.append(i))
    local = optimize_many(tasks, max_workers=2, progress=False)
    assert sorted(seen) == [0, 1]
    assert [r.criterion for r in remote] == ["ITAE", "IAE"]
    for r, loc in zip(remote, local):
        np.testing.assert_array_equal(r.x, loc.x)
        assert r.fun == loc.fun and r.nfev == loc.nfev


def test_landscape_on_the_cluster_equals_local(cluster, paper):
    arm, ref = paper
    kw = dict(x_values=[10.0, 40.0], y_values=[2.0, 5.0], switch="sat", settings=arm.sim_settings.replace(horizon=0.2))
    local = landscape(arm, ref, **kw)
    with dask_executor(cluster.scheduler_address) as ex:
        remote = landscape(arm, ref, chunk=2, executor=ex, **kw)
    assert remote.metrics.keys() == local.metrics.keys()
    for key in local.metrics:
        np.testing.assert_array_equal(remote.metrics[key], local.metrics[key])
    assert remote.settings == local.settings


def test_an_error_on_a_worker_arrives_as_itself(cluster, paper):
    arm, ref = paper
    with dask_executor(cluster.scheduler_address) as ex, pytest.raises(pinvsc.errors.ChoiceError, match="MSE"):
        optimize_many([dict(arm=arm, ref=ref, criterion="MSE")], executor=ex, progress=False)


def test_no_scheduler_is_a_clear_error_quickly():
    t0 = time.perf_counter()
    with pytest.raises(ClusterError, match="tcp://127.0.0.1:1") as info:
        with dask_executor("tcp://127.0.0.1:1", timeout=1):
            pass
    assert time.perf_counter() - t0 < 5
    assert isinstance(info.value, PinvscError) and "reachable" in str(info.value)


@pytest.mark.parametrize("address", ["not an address", "foo://host:8786", "", None])
def test_malformed_address(address):
    with pytest.raises(ClusterError, match="address") as info:
        with dask_executor(address, timeout=1):
            pass
    assert repr(address) in str(info.value)


def test_a_port_that_is_not_a_scheduler():
    """A server that accepts but never speaks Dask (the dashboard's port) fails within the timeout."""
    import socket

    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen()
        address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.perf_counter()
        with pytest.raises(ClusterError, match="no Dask scheduler answered") as info:
            with dask_executor(address, timeout=1):
                pass
        assert time.perf_counter() - t0 < 5 and address in str(info.value)


def test_dask_missing_says_how_to_install(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(ClusterError, match=r'tcp://HOST:8786.*pip install "dask\[distributed\]"'):
        with dask_executor("tcp://HOST:8786"):
            pass


def test_cli_dask_flag_runs_optimize_and_landscape_on_the_cluster(cluster, tmp_path, capsys):
    from pinvsc.cli.parser import main

    quick = ["--horizon", "0.3", "--maxiter", "2", "--quiet", "--set", "optimize.basin_check=0"]
    assert main(["optimize", *quick, "--out", str(tmp_path / "local.json")]) == 0
    assert main(["optimize", *quick, "--dask", cluster.scheduler_address, "--out", str(tmp_path / "dask.json")]) == 0
    local, remote = (json.loads((tmp_path / f).read_text()) for f in ("local.json", "dask.json"))
    assert remote["x"] == local["x"] and remote["fun"] == local["fun"]
    assert main(["landscape", "--switch", "sat", "--lam", "10,20", "--gamma", "3,4", "--horizon", "0.3",
                 "--dask", cluster.scheduler_address, "--out", str(tmp_path / "maps")]) == 0
    assert (tmp_path / "maps" / "landscape_sat.json").is_file()
    assert main(["optimize", *quick, "--dask", "tcp://127.0.0.1:1"]) == 2
    assert "127.0.0.1:1" in capsys.readouterr().err


def test_a_registered_criterion_reaches_the_cluster(cluster, paper, tmp_path, monkeypatch):
    """A criterion registered here is registered on the workers too (its module installed there)."""
    import importlib
    import sys

    from pinvsc.sim.integrals import register_criterion, unregister_criterion

    name = "pinvsc_test_dask_criterion"
    (tmp_path / f"{name}.py").write_text("import numpy as np\n\n\ndef peak(err, t):\n"
                                         "    return np.max(np.abs(err), axis=-1)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    arm, ref = paper
    tasks = [dict(arm=arm, ref=ref, criterion="PEAKD", options={"maxiter": 3, "basin_check": 0},
                  settings=replace(arm.sim_settings, horizon=0.2))]
    register_criterion("PEAKD", importlib.import_module(name).peak)
    try:
        with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
            with dask_executor(cluster.scheduler_address) as ex, pytest.raises(ParameterError, match=name):
                optimize_many(tasks, executor=ex, progress=False)  # not installed there: the task says so
            client.run(lambda p: sys.path.insert(0, p), str(tmp_path))  # "installed on the cluster's machines"
            with dask_executor(cluster.scheduler_address) as ex:
                remote = optimize_many(tasks, executor=ex, progress=False)
        local = pinvsc.optimize(**{**tasks[0], "options": {**tasks[0]["options"], "progress": False}})
    finally:
        unregister_criterion("PEAKD")
        sys.modules.pop(name, None)
    np.testing.assert_array_equal(remote[0].x, local.x)
    assert remote[0].fun == local.fun and remote[0].metrics["PEAKD"] == local.metrics["PEAKD"]
