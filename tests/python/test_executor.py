"""Sweeps on a concurrent.futures.Executor: threads, processes and a local Dask
cluster give the in-process numbers bit for bit; models and maps pickle."""

import concurrent.futures as cf
import multiprocessing
import pickle

import numpy as np
import pytest

import standstill as ss


@pytest.fixture(scope="module")
def design():
    m = ss.model("small-bike-lateral", motor=True)
    a, b = m.linearize()
    ad, bd = ss.c2d(a, b, 0.01)
    k, _, _ = ss.dlqr(ad, bd, np.diag([100.0, 1.0, 1.0, 0.1, 0.1]), 1e-3)
    grid = {"roll": np.radians(np.linspace(-6, 6, 7)), "roll_rate": np.radians(np.linspace(-40, 40, 5))}
    settings = dict(dt=0.01, input_limit=30.0, duration=2.0)
    return m, k, grid, settings


def assert_same_map(a, b):
    assert a.axes == b.axes
    for x, y in zip(a.values, b.values):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.recovered, b.recovered)
    np.testing.assert_array_equal(a.outcome, b.outcome)
    assert a.outcome_time_s.tobytes() == b.outcome_time_s.tobytes()
    assert a.metrics.keys() == b.metrics.keys()
    for key in a.metrics:
        assert a.metrics[key].tobytes() == b.metrics[key].tobytes(), key


def test_models_and_maps_pickle(design):
    m, k, grid, settings = design
    for model in (m, ss.model("small-bike-vertical"), ss.linear_model([[0.0, 1.0], [2.0, 0.0]], [[0.0], [1.0]])):
        again = pickle.loads(pickle.dumps(model))
        assert (again.name, again.nx, again.nu, again.motor) == (model.name, model.nx, model.nu, model.motor)
        x, u = np.linspace(0.01, 0.05, model.nx), np.full(model.nu, 0.3)
        assert again.f(x, u).tobytes() == model.f(x, u).tobytes()
    one = ss.recovery_map(m, k, grid, **settings)
    assert_same_map(pickle.loads(pickle.dumps(one)), one)


def test_thread_and_process_executors_give_the_in_process_map(design):
    m, k, grid, settings = design
    reference = ss.recovery_map(m, k, grid, **settings)
    assert reference.recovered.any() and not reference.recovered.all()
    with cf.ThreadPoolExecutor(max_workers=2) as pool:
        assert_same_map(ss.recovery_map(m, k, grid, executor=pool, chunks=3, **settings), reference)
    # Spawned workers: a fresh interpreter that unpickles the model by its preset.
    context = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=context) as pool:
        assert_same_map(ss.recovery_map(m, k, grid, executor=pool, **settings), reference)
        ks = np.stack([k, 0.5 * k, 2.0 * k])
        batch = ss.max_recoverable_batch(m, ks, executor=pool, chunks=2, **settings,
                                         search={"tolerance": np.radians(0.5)})
    local = ss.max_recoverable_batch(m, ks, **settings, search={"tolerance": np.radians(0.5)})
    assert batch["status"] == local["status"]
    for key in ("recovered", "failed", "simulations"):
        assert np.asarray(batch[key]).tobytes() == np.asarray(local[key]).tobytes(), key


def test_a_local_dask_cluster_gives_the_in_process_map(design):
    distributed = pytest.importorskip("dask.distributed")
    m, k, grid, settings = design
    reference = ss.recovery_map(m, k, grid, **settings)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = ss.recovery_map(m, k, grid, executor=client, chunks=4, **settings)
    assert_same_map(on_dask, reference)


def test_bad_executors_and_chunks_are_refused_before_any_work(design):
    m, k, grid, settings = design
    with pytest.raises(ValueError, match="submit"):
        ss.recovery_map(m, k, grid, executor=object(), **settings)
    with cf.ThreadPoolExecutor(max_workers=1) as pool:
        with pytest.raises(ValueError, match="chunks"):
            ss.recovery_map(m, k, grid, executor=pool, chunks=0, **settings)
        # A bad argument is reported in this process, as without an executor.
        with pytest.raises(ValueError, match="grid"):
            ss.recovery_map(m, k, {"roll": [0.0]}, executor=pool, **settings)
