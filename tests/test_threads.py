"""The thread policy: fixed counts, the environment variable, serial for small work, the
free-core cap, and serial and parallel kernels compiled from one source."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from bones import _threads
from bones._threads import get_threads, parallel_for, set_threads


@pytest.fixture(autouse=True)
def _automatic(monkeypatch):
    monkeypatch.delenv(_threads.ENV, raising=False)
    set_threads(None)
    yield
    set_threads(None)


def test_set_threads_fixes_the_count_and_none_returns_to_the_free_cores():
    set_threads(3)
    assert get_threads() == 3
    set_threads(None)
    assert 1 <= get_threads() <= _threads.usable_cores()


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "2"])
def test_set_threads_refuses_what_is_not_a_thread_count(bad):
    with pytest.raises(ValueError, match="threads"):
        set_threads(bad)


def test_the_environment_variable_sets_the_count_unless_set_threads_did(monkeypatch):
    monkeypatch.setenv(_threads.ENV, "5")
    assert get_threads() == 5
    set_threads(2)
    assert get_threads() == 2
    monkeypatch.setenv(_threads.ENV, "many")
    set_threads(None)
    with pytest.raises(ValueError, match=_threads.ENV):
        get_threads()


def test_small_work_runs_serially_and_large_work_on_at_most_one_thread_per_share():
    set_threads(4)
    assert parallel_for(10, min_per_thread=100) == 1
    assert parallel_for(199, min_per_thread=100) == 1
    assert parallel_for(200, min_per_thread=100) == 2
    assert parallel_for(10**9, min_per_thread=100) == 4
    set_threads(1)
    assert parallel_for(10**9, min_per_thread=100) == 1


def test_free_cores_leave_out_the_cores_other_processes_use(monkeypatch):
    monkeypatch.setattr(_threads, "usable_cores", lambda: 8)
    monkeypatch.setattr(_threads, "_others_running", lambda: 3.0)
    monkeypatch.setattr(_threads, "_load_cache", [-1.0, 1.0])
    assert _threads.free_cores() == 5
    monkeypatch.setattr(_threads, "_others_running", lambda: 20.0)
    monkeypatch.setattr(_threads, "_load_cache", [-1.0, 1.0])
    assert _threads.free_cores() == 1
    assert parallel_for(10**9, min_per_thread=100) == 1


def test_others_running_reads_a_plausible_count():
    n = _threads._others_running()
    assert 0 <= n < 10_000


def test_kernel_pair_compiles_a_serial_and_a_parallel_variant_that_agree():
    from bones.pose import _kernels

    assert _kernels.FK3D.serial.targetoptions.get("parallel", False) is False
    assert _kernels.FK3D.parallel.targetoptions.get("parallel") is True
    assert _kernels.fk3d is _kernels.FK3D.parallel
    from scipy.spatial.transform import Rotation

    n, j = 64, 5
    quat = Rotation.random(n * j, random_state=2).as_quat()[:, [3, 0, 1, 2]].reshape(n, j, 4)
    rng = np.random.default_rng(0)
    args = (np.ascontiguousarray(quat), rng.normal(size=(n, j, 3)),
            rng.uniform(0.5, 2, (n, j, 3)), rng.uniform(0, 2, (n, j)),
            np.array([-1, 0, 1, 1, 0]), np.zeros(j, dtype=np.int64))
    serial = np.empty((n, j, 4, 4))
    parallel = np.empty((n, j, 4, 4))
    _kernels.FK3D.serial(*args, serial)
    _threads.run_parallel(_kernels.FK3D.parallel, 2, *args, parallel)
    np.testing.assert_array_equal(serial, parallel)
    picked = np.empty((n, j, 4, 4))
    set_threads(2)
    _kernels.FK3D(10**9, *args, picked)
    np.testing.assert_array_equal(serial, picked)


def test_openmp_workers_are_told_to_sleep_not_spin():
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "KMP_BLOCKTIME")}
    code = ("import os\nfrom bones.math import _scalar\n"
            "print(os.environ['OMP_WAIT_POLICY'], os.environ['KMP_BLOCKTIME'])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env=env)
    assert done.stdout.split() == ["PASSIVE", "0"]
    env["OMP_WAIT_POLICY"] = "ACTIVE"          # the user's own choice is kept
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env=env)
    assert done.stdout.split() == ["ACTIVE", "0"]
