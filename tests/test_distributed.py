"""Distributed frames: the morph crosses to each worker once (pool initializer, Dask scatter,
one shared file), workers are pinned to their share of the cores, and the bytes are serial's."""
from __future__ import annotations

import logging
import os
import pickle
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest
from distributed import Client, LocalCluster

from bipcad import BIP, BipcadError, ExactBIP, InvalidParameter, shapes
from bipcad.export import workers as export_workers
from bipcad.export.frames import SharedMorph, export_frames, process_pool, worker_cores

TIMES = [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0]  # more frames than workers


class CountedBIP(BIP):
    """A convex BIP that counts how it travels: ``dumps`` counts its pickling in this
    process; every unpickling appends the worker's pid to ``LOG/loads``, every frame
    ``pid cores...`` (its CPU set while computing it) to ``LOG/frames``."""

    dumps = 0

    def __init__(self, bip, log):
        super().__init__(bip.controls, bip.basis, bip.span, bip.structure, bip.exact)
        self.log = str(log)

    def __getstate__(self):
        type(self).dumps += 1
        return self.__dict__.copy()

    def __setstate__(self, state):
        self.__dict__.update(state)
        with open(os.path.join(self.log, "loads"), "a") as fh:
            fh.write(f"{os.getpid()}\n")

    def frame_arrays(self, t):
        with open(os.path.join(self.log, "frames"), "a") as fh:
            fh.write(" ".join(map(str, [os.getpid(), *sorted(os.sched_getaffinity(0))])) + "\n")
        return super().frame_arrays(t)


class Unpicklable(BIP):
    """A BIP holding a lambda: no process can be sent it."""

    def __init__(self, bip):
        super().__init__(bip.controls, bip.basis, bip.span, bip.structure, bip.exact)
        self.hook = lambda t: t


class FlakyBIP(BIP):
    def frame_arrays(self, t):
        if abs(t - 0.5) < 1e-12:
            raise RuntimeError("boom at 0.5")
        return super().frame_arrays(t)


@pytest.fixture(scope="module")
def convex():
    return BIP.build([shapes.box((2, 1, 1)), shapes.uv_sphere(1, 10, 5, center=(3, 0, 2)),
                      shapes.cone(1, 2, 10, center=(6, 0, 2))])


@pytest.fixture(scope="module")
def nonconvex():
    return ExactBIP.build([shapes.l_prism(center=(3, 3, 3)), shapes.box(center=(-3, 0, 0))])


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        yield c


def _lines(path):
    return path.read_text().split() if path.exists() else []


def _frame_cpus(log):
    """{pid: set of CPU sets it computed frames with}."""
    out: dict[int, set] = {}
    for line in (log / "frames").read_text().splitlines():
        pid, *cores = map(int, line.split())
        out.setdefault(pid, set()).add(tuple(cores))
    return out


def _same_files(a, b):
    assert sorted(os.listdir(a)) == sorted(os.listdir(b))
    for name in os.listdir(a):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_worker_cores():
    assert worker_cores(range(16), 2, 0) == list(range(8))
    assert worker_cores(range(16), 2, 1) == list(range(8, 16))
    assert worker_cores(range(16), 4, 3, threads=2) == [6, 7]
    assert worker_cores([0, 1], 2, 0) == [0] and worker_cores([0, 1], 2, 1) == [1]
    assert [worker_cores([0, 1], 4, s) for s in range(4)] == [[0], [1], [0], [1]]  # more workers than cores
    assert worker_cores([3, 5, 7], 1, 0) == [3, 5, 7]
    assert worker_cores([0, 1], 1, 0, threads=8) == [0, 1]  # capped at the machine
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(InvalidParameter):
            worker_cores(range(4), 2, 0, threads=bad)
    with pytest.raises(InvalidParameter):
        worker_cores(range(4), 0, 0)


@pytest.mark.parametrize("fmt", ["stl", "3mf"])
def test_two_workers_give_serial_bytes(nonconvex, client, tmp_path, fmt):
    serial = export_frames(nonconvex, TIMES, tmp_path / "serial", fmt=fmt, progress=False)
    runs = {"jobs": export_frames(nonconvex, TIMES, tmp_path / "jobs", fmt=fmt, progress=False, jobs=2),
            "dask": export_frames(nonconvex, TIMES, tmp_path / "dask", fmt=fmt, progress=False, executor=client),
            "dask-executor": export_frames(nonconvex, TIMES, tmp_path / "dask-executor", fmt=fmt, progress=False,
                                           executor=client.get_executor())}
    if fmt == "stl":  # two cores each: workers from the forkserver, the morph through their initializer
        runs["forkserver"] = export_frames(nonconvex, TIMES, tmp_path / "forkserver", fmt=fmt, progress=False,
                                           jobs=2, threads=2)
    with process_pool(2) as pool:
        runs["process_pool"] = export_frames(nonconvex, TIMES, tmp_path / "process_pool", fmt=fmt, progress=False,
                                             executor=pool)
    with ProcessPoolExecutor(2) as pool:
        runs["file"] = export_frames(nonconvex, TIMES, tmp_path / "file", fmt=fmt, progress=False, executor=pool)
    for name, doc in runs.items():
        _same_files(tmp_path / "serial", tmp_path / name)
        assert doc["frames"] == serial["frames"], name


def test_own_pool_sends_the_morph_once_per_worker(convex, tmp_path):
    log = tmp_path / "log"
    log.mkdir()
    bip = CountedBIP(convex, log)
    CountedBIP.dumps = 0
    export_frames(bip, TIMES, tmp_path / "out", progress=False, jobs=2, threads=1)
    assert CountedBIP.dumps == 1  # pickled once here for 9 frames, not once per frame
    loads = _lines(log / "loads")
    assert 1 <= len(loads) <= 2 and len(set(loads)) == len(loads)  # each worker unpickled it once
    cpus = _frame_cpus(log)
    assert set(cpus) <= set(map(int, loads)) and sum(1 for _ in open(log / "frames")) == len(TIMES)
    every = sorted(os.sched_getaffinity(0))
    for pid, sets in cpus.items():  # each worker on one core of its own
        assert len(sets) == 1 and len(next(iter(sets))) == 1
    if len(every) >= 2 and len(cpus) == 2:
        assert len({s for sets in cpus.values() for s in sets}) == 2
    _same_files(tmp_path / "out", _serial(convex, tmp_path))


def _serial(bip, tmp_path):
    out = tmp_path / "serial"
    if not out.exists():
        export_frames(bip, TIMES, out, progress=False)
    return out


def test_any_process_executor_reads_the_morph_once_per_worker(convex, tmp_path, monkeypatch):
    log = tmp_path / "log"
    log.mkdir()
    # a temporary folder of this test's own: tests running beside it (pytest -n) make bipcad-morph-*
    # folders of their own in the shared one, which the check below would count as left behind
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(export_workers.tempfile, "tempdir", str(tmp_path / "tmp"))
    bip = CountedBIP(convex, log)
    CountedBIP.dumps = 0
    before = set(os.listdir(export_workers.tempfile.gettempdir()))
    with ProcessPoolExecutor(2) as pool:
        export_frames(bip, TIMES, tmp_path / "out", progress=False, executor=pool)
    assert CountedBIP.dumps == 1
    loads = _lines(log / "loads")
    assert 1 <= len(loads) <= 2 and len(set(loads)) == len(loads)
    left = {n for n in set(os.listdir(export_workers.tempfile.gettempdir())) - before if n.startswith("bipcad-morph-")}
    assert not left  # the shared file is removed after the export
    _same_files(tmp_path / "out", _serial(convex, tmp_path))
    # what a frame's task carries: the key and the file's name, not the morph
    assert len(pickle.dumps(SharedMorph("0" * 64, "/tmp/bipcad-morph-x/" + "0" * 64 + ".pickle"))) < 400
    assert len(pickle.dumps(bip)) > 5000


def test_a_thread_pool_never_pickles_the_morph(convex, tmp_path):
    log = tmp_path / "log"
    log.mkdir()
    CountedBIP.dumps = 0
    with ThreadPoolExecutor(2) as pool:
        export_frames(CountedBIP(convex, log), TIMES, tmp_path / "out", progress=False, executor=pool)
    assert CountedBIP.dumps == 0 and not (log / "loads").exists()


def test_dask_scatters_the_morph_once_and_pins_its_workers(convex, client, tmp_path):
    log = tmp_path / "log"
    log.mkdir()
    bip = CountedBIP(convex, log)
    cpus_before = client.run(export_workers._worker_cpus)
    CountedBIP.dumps = 0
    export_frames(bip, TIMES, tmp_path / "out", progress=False, executor=client)
    assert CountedBIP.dumps == 1
    loads = _lines(log / "loads")
    workers = {pid for _, pid, _ in cpus_before.values()}
    assert 1 <= len(loads) <= 2 and len(set(loads)) == len(loads) and set(map(int, loads)) <= workers
    seen = _frame_cpus(log)
    host = sorted(next(iter(cpus_before.values()))[2])
    slots = {tuple(worker_cores(host, 2, s)) for s in range(2)}
    for pid, sets in seen.items():  # pinned to its share while computing frames
        assert len(sets) == 1 and next(iter(sets)) in slots
    if len(seen) == 2 and len(host) >= 2:
        assert len({s for sets in seen.values() for s in sets}) == 2
    assert client.run(export_workers._worker_cpus) == cpus_before  # their cores given back
    _same_files(tmp_path / "out", _serial(convex, tmp_path))
    # the same morph again: the workers kept it under its key, nothing is unpickled
    export_frames(bip, TIMES[:3], tmp_path / "again", progress=False, executor=client)
    assert _lines(log / "loads") == loads and CountedBIP.dumps == 2


def test_dask_unpinned_when_asked(convex, client, tmp_path):
    log = tmp_path / "log"
    log.mkdir()
    export_frames(CountedBIP(convex, log), TIMES[:4], tmp_path / "out", progress=False, executor=client, pin=False)
    full = {tuple(cores) for _, _, cores in client.run(export_workers._worker_cpus).values()}
    assert {s for sets in _frame_cpus(log).values() for s in sets} <= full


def test_dask_failing_frame_leaves_nothing(convex, client, tmp_path):
    flaky = FlakyBIP(convex.controls, convex.basis, convex.span, convex.structure, convex.exact)
    with pytest.raises(BipcadError, match=r"frame 4 \(t = 0.5\) failed.*boom at 0.5"):
        export_frames(flaky, TIMES, tmp_path / "out", progress=False, executor=client)
    assert not (tmp_path / "out").exists() or os.listdir(tmp_path / "out") == []


def test_process_pool_pins_each_worker(tmp_path):
    every = sorted(os.sched_getaffinity(0))
    with process_pool(2, threads=1) as pool:
        got = dict(pool.map(_cpus_after_a_while, range(4)))
    slots = [worker_cores(every, 2, s, 1) for s in range(2)]
    assert all(c in slots for c in got.values())
    if len(got) == 2 and len(every) >= 2:
        assert sorted(got.values()) == sorted(slots)
    if len(every) >= 2:  # more than one core each: a fresh process (forkserver), pinned to its two
        with process_pool(1, threads=2) as pool:
            assert pool._mp_context.get_start_method() == "forkserver"
            assert pool.submit(_cpus_after_a_while, 0).result()[1] == every[:2]
    with process_pool(2, pin=False) as pool:
        assert {tuple(c) for c in dict(pool.map(_cpus_after_a_while, range(2))).values()} == {tuple(every)}
    with pytest.raises(InvalidParameter, match="threads"):
        export_frames(BIP.build([shapes.box(), shapes.octahedron()]), [0.5], tmp_path / "x", progress=False,
                      jobs=2, threads=0)
    assert not (tmp_path / "x").exists()


def _cpus_after_a_while(_):
    time.sleep(0.3)  # so that the tasks spread over the workers
    return os.getpid(), sorted(os.sched_getaffinity(0))


def test_unpicklable_morph_is_one_message(convex, tmp_path):
    with pytest.raises(BipcadError, match="cannot be sent to worker processes.*jobs=1"):
        export_frames(Unpicklable(convex), TIMES, tmp_path / "out", progress=False, jobs=2)
    assert not (tmp_path / "out").exists() or os.listdir(tmp_path / "out") == []
    with ThreadPoolExecutor(2) as pool:  # a thread pool needs no pickle
        export_frames(Unpicklable(convex), TIMES[:2], tmp_path / "threads", progress=False, executor=pool)


def test_a_worker_without_the_file_says_what_to_do():
    with pytest.raises(BipcadError, match="not on this worker.*distributed.Client.*TMPDIR"):
        export_workers._morph("f" * 64, path="/nonexistent/bipcad-morph/x.pickle")
    with pytest.raises(BipcadError, match="never sent to this worker"):
        pickle.loads(pickle.dumps(SharedMorph("e" * 64)))
    data = pickle.dumps([1, 2])
    with pytest.raises(BipcadError, match="not the ones sent"):
        export_workers._morph("d" * 64, data)


def test_cli_scheduler_gives_serial_bytes(client, tmp_path):
    """bipcad morph --scheduler ADDRESS: the frames computed on the cluster are serial's bytes."""
    from bipcad.cli import main

    controls = [shapes.box((2, 1, 1)), shapes.uv_sphere(1, 10, 5, center=(3, 0, 2))]
    for i, c in enumerate(controls):
        c.to_trimesh().export(tmp_path / f"c{i}.stl")
    args = [str(tmp_path / "c0.stl"), str(tmp_path / "c1.stl"), "-t", "0:1:4", "-q"]
    assert main(["morph", *args, "-o", str(tmp_path / "serial")]) == 0
    address = client.scheduler.address
    assert main(["morph", *args, "-o", str(tmp_path / "dask"), "--scheduler", address, "--threads", "1"]) == 0
    _same_files(tmp_path / "serial", tmp_path / "dask")
    assert main(["morph", *args, "-o", str(tmp_path / "both"), "--scheduler", address, "--jobs", "2"]) == 2
    assert main(["morph", *args, "-o", str(tmp_path / "none"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert not (tmp_path / "both").exists() and not (tmp_path / "none").exists()
    assert main(["morph", *args, "--glb", str(tmp_path / "m.glb"), "--scheduler", address]) == 2
