"""One spec, every backend, the same table; a lost worker and Ctrl-C lose nothing.

Serial, two local processes and a two-worker Dask LocalCluster must write the
same file byte for byte (the table is sorted by point when complete).  A worker
killed mid-sweep (SIGKILL: no chance to clean up) and a Ctrl-C followed by
--resume must end with every point once, equal to the serial table.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest
from deps import require
from sweep_helpers import KP, SHORT_SCENE, popen, table_lines, write

from soft_gripper.cli import main
from soft_gripper.sweep import load_spec, run
from soft_gripper.sweep.run import dask_client

distributed = require("distributed")
psutil = require("psutil")


N_SIM = 10


class Quiet:
    def add(self, n, force=False):
        pass


@pytest.fixture(scope="module")
def specs(tmp_path_factory):
    d = tmp_path_factory.mktemp("specs")
    write(d, "short.yaml", SHORT_SCENE)
    predict = write(
        d,
        "predict.yaml",
        {
            "compute": "predict",
            "batch": 5,
            "grid": {
                "theta1_deg": {"start": 4, "stop": 10, "num": 4},
                "theta2_deg": {"start": 2, "stop": 12, "num": 6},
            },
        },
    )
    simulate = write(
        d,
        "simulate.yaml",
        {
            "scene": "short.yaml",
            "compute": "simulate",
            "batch": 1,
            "samples": {
                "n": N_SIM,
                "seed": 5,
                "method": "lhs",
                "uniform": {"gripper.E": [2.0e5, 2.6e5], KP: [250.0, 350.0]},
            },
        },
    )
    ref = {}
    for name, path in (("predict", predict), ("simulate", simulate)):
        run(load_spec(path), d / f"serial_{name}", workers=1, progress=Quiet())
        ref[name] = (d / f"serial_{name}" / "results.csv").read_text()
    return {"predict": predict, "simulate": simulate, "ref": ref}


@pytest.fixture(scope="module")
def client():
    """One two-worker LocalCluster for the module (its start-up is the slow part): the one
    ``--scheduler local`` starts."""
    c, cluster = dask_client("local", 2)
    yield c
    c.close()
    cluster.close()


def test_the_local_clusters_workers_run_without_the_profiler(client):
    """No dashboard, so the workers' statistical profiler (a stack walk every 10 ms under
    the GIL) is off: the setting reaches the worker processes."""
    import dask

    on = client.run(lambda: dask.config.get("distributed.worker.profile.enabled"))
    assert len(on) == 2 and not any(on.values()), on
    assert dask.config.get("distributed.worker.profile.enabled")  # this process's own: unchanged


@pytest.mark.parametrize("name", ["predict", "simulate"])
def test_serial_processes_and_local_cluster_give_the_same_table(specs, client, tmp_path, name):
    spec = load_spec(specs[name])
    run(spec, tmp_path / "procs", workers=2, progress=Quiet())
    run(spec, tmp_path / "dask", client=client, progress=Quiet())
    ref = specs["ref"][name]
    assert len(ref.splitlines()) == spec.n_points + 1
    assert (tmp_path / "procs" / "results.csv").read_text() == ref
    assert (tmp_path / "dask" / "results.csv").read_text() == ref


def test_dask_tasks_of_several_batches_give_the_same_table(specs, client, tmp_path, monkeypatch):
    """A Dask task carries several batches (sweep.run.task_groups); each still starts from
    its own warm start, so the table is the serial one (one task per worker thread here:
    every task holds several batches)."""
    import importlib

    run_module = importlib.import_module("soft_gripper.sweep.run")  # the module, not run()
    spec = load_spec(specs["predict"])
    batches = run_module._batches(spec, set())
    groups = run_module.task_groups(batches, 2)
    assert sorted(b for g in groups for b in g) == batches  # each batch once
    assert len(groups) <= run_module.TASKS_PER_THREAD * 2
    # dealt across the sweep (the groups cost alike), not cut into consecutive runs
    assert all(g[1][0] - g[0][0] == len(groups) for g in groups if len(g) > 1)
    monkeypatch.setattr(run_module, "TASKS_PER_THREAD", 1)
    groups = run_module.task_groups(batches, 2)
    assert len(groups) == 2 and all(len(g) > 1 for g in groups), [len(g) for g in groups]
    run(spec, tmp_path / "dask", client=client, progress=Quiet())
    assert (tmp_path / "dask" / "results.csv").read_text() == specs["ref"]["predict"]


def _wait_rows(out, n, proc=None, timeout=300):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        f = out / "results.csv"
        if f.exists() and len(f.read_text().splitlines()) - 1 >= n:
            return
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the sweep ended before {n} rows: {proc.stderr.read()}")
        time.sleep(0.05)
    raise AssertionError(f"no {n} rows in {timeout} s")


def _sweep_and(spec, out, workers, action):
    """Start the console script, do ``action(process)`` after its first row, let it end
    (the first row comes after the kernels' load; the others ~0.1 s apart)."""
    p = popen("sweep", spec, "--out", out, "--workers", workers)
    try:
        _wait_rows(out, 1, p)
        action(p)
        _, err = p.communicate(timeout=600)
    finally:
        if p.poll() is None:
            p.kill()
    return p, err


def test_the_payload_is_one_object_on_the_cluster_and_back_to_back_sweeps_share_no_key(
    specs, client, tmp_path
):
    """While a sweep runs, the cluster holds its payload as one object under a key of its
    own content, not the payload's fields under their names ("digest", "scene_data", ...:
    what ``scatter`` makes of a dict), which every sweep would share: then the release of
    one sweep's payload could cancel the next one's tasks ("lost dependencies", seen when
    the bench ran two sweeps on one client). The same spec twice back to back (the same
    payload: a key hashed from the content would be shared too) both finish whole; with
    either shared key this test fails."""
    seen = []

    class Spy:
        def add(self, n, force=False):
            seen.append(set(client.who_has()))

    spec = load_spec(specs["predict"])
    run(spec, tmp_path / "a", client=client, progress=Spy())
    fields = set(spec.payload())
    assert seen and all(not (keys & fields) for keys in seen), seen
    run(spec, tmp_path / "b", client=client, progress=Quiet())
    for out in ("a", "b"):
        assert (tmp_path / out / "results.csv").read_text() == specs["ref"]["predict"]


def test_a_killed_local_worker_loses_nothing(specs, tmp_path):
    out = tmp_path / "out"

    def kill_a_worker(p):
        kids = psutil.Process(p.pid).children()
        assert kids, "no worker processes"
        os.kill(kids[0].pid, signal.SIGKILL)

    p, err = _sweep_and(specs["simulate"], out, "2", kill_a_worker)
    assert p.returncode == 0, err
    assert "a worker process died; retrying" in err
    assert (out / "results.csv").read_text() == specs["ref"]["simulate"]


def test_ctrl_c_then_resume_finishes_the_rest(specs, tmp_path, capsys):
    out = tmp_path / "out"
    p, err = _sweep_and(specs["simulate"], out, "1", lambda p: p.send_signal(signal.SIGINT))
    assert p.returncode == 130, err
    assert "--resume" in err
    done = table_lines(out)[1:]
    assert 1 <= len(done) < N_SIM
    args = ["sweep", str(specs["simulate"]), "--out", str(out), "--workers", "1"]
    assert main(args) == 2 and "--resume" in capsys.readouterr().err  # no silent overwrite
    assert main(args + ["--resume"]) == 0
    assert (out / "results.csv").read_text() == specs["ref"]["simulate"]
    assert f"{N_SIM - len(done)} run now" in capsys.readouterr().out


def test_resume_drops_a_cut_line_and_an_incomplete_batch(specs, tmp_path):
    """What a kill during a write leaves: the complete batches are kept, the rest rerun."""
    spec = load_spec(specs["predict"])  # batches of 5 points
    out = tmp_path / "out"
    ref = specs["ref"]["predict"].splitlines(keepends=True)
    (out).mkdir()
    # batch 0 complete, batch 1 three rows, then a line cut in the middle
    (out / "results.csv").write_text("".join(ref[: 1 + 5 + 3]) + ref[9][:17])
    run(spec, tmp_path / "scratch", workers=1, progress=Quiet())  # writes sweep.json
    (out / "sweep.json").write_text((tmp_path / "scratch" / "sweep.json").read_text())
    info = run(spec, out, workers=1, resume=True, progress=Quiet())
    assert info["computed"] == spec.n_points - 5
    assert (out / "results.csv").read_text() == specs["ref"]["predict"]


def test_a_killed_dask_worker_loses_nothing(specs, client, tmp_path):
    spec = load_spec(specs["simulate"])
    out = tmp_path / "out"
    pids = list(client.run(os.getpid).values())
    killer = threading.Thread(target=lambda: (_wait_rows(out, 2), os.kill(pids[0], signal.SIGKILL)))
    killer.start()
    run(spec, out, client=client, progress=Quiet())
    killer.join(timeout=60)
    assert (out / "results.csv").read_text() == specs["ref"]["simulate"]
    client.wait_for_workers(2, timeout=120)


def test_scheduler_without_a_cluster_names_the_problem(specs, tmp_path, capsys):
    assert (
        main(
            [
                "sweep",
                str(specs["predict"]),
                "--out",
                str(tmp_path / "o"),
                "--scheduler",
                "tcp://127.0.0.1:9",
            ]
        )
        == 2
    )
    assert "tcp://127.0.0.1:9" in capsys.readouterr().err
