"""Worker processes and the programs bipcad runs (issue 30, round three: 6, 11, 16).

A killed run's workers die with it and its folder's lock is taken over; a group SIGTERM
ends a ``--jobs 2`` run in bounded time with no worker and no staging left.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from bipcad import shapes


# The run pauses (MARK written) once its first frame is written; its workers go on meanwhile.
DRIVER = r'''
import os, sys, time
import bipcad.export.frames as frames
write = frames._write_staged
seen = [0]
def slow_write(stage, name, data):
    out = write(stage, name, data)
    seen[0] += 1
    if seen[0] == 1:
        with open(os.environ["MARK"], "w") as fh:
            fh.write(str(os.getpid()))
        end = time.time() + 60
        while time.time() < end:
            time.sleep(0.05)
    return out
if __name__ == "__main__":  # a forkserver imports this file again
    frames._write_staged = slow_write
    from bipcad.cli import main
    sys.exit(main(sys.argv[1:]))
'''


@pytest.fixture
def boxes(tmp_path):
    """Three convex control files (each run on them is fast)."""
    paths = []
    for i, (size, centre) in enumerate([((2, 1, 1), (4, 0, 0)), ((1, 2, 1), (0, 4, 0)), ((1, 1, 2), (7, 7, 7))]):
        p = tmp_path / f"box{i}.stl"
        shapes.box(size, center=centre).to_trimesh().export(p)
        paths.append(str(p))
    return paths


def _cli(*argv, cwd=None, timeout=120, env=None):
    return subprocess.run([sys.executable, "-m", "bipcad.cli", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env=env)


def _stat(pid: int) -> list[str] | None:
    """The fields of /proc/PID/stat after the command's name (state first), None if gone."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return None


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (workers, a forkserver, the resource tracker)."""
    children: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        fields = _stat(int(name)) if name.isdigit() else None
        if fields:
            children.setdefault(int(fields[1]), []).append(int(name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _living(pids) -> list[int]:
    """Those of ``pids`` still running (a zombie is not)."""
    return [p for p in pids if (_stat(p) or ["Z"])[0] not in ("Z", "X")]


def _start(tmp_path, argv, **popen):
    mark = tmp_path / f"mark-{time.monotonic_ns()}"
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    proc = subprocess.Popen([sys.executable, str(driver), *map(str, argv)], cwd=tmp_path,
                            env=dict(os.environ, MARK=str(mark)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **popen)
    end = time.monotonic() + 90
    while not mark.exists():
        if proc.poll() is not None or time.monotonic() > end:
            proc.kill()
            pytest.fail(f"the run never reached its pause: {proc.communicate()}")
        time.sleep(0.02)
    return proc


def _wait_gone(pids, seconds: float) -> list[int]:
    end = time.monotonic() + seconds
    while _living(pids) and time.monotonic() < end:
        time.sleep(0.05)
    return _living(pids)


@pytest.mark.parametrize("threads", ["1", "2"])  # forked workers; workers from the forkserver
def test_sigkill_takes_the_workers_along_and_a_rerun_succeeds(tmp_path, boxes, threads):
    argv = ["morph", *boxes, "-t", "0:1:12", "-o", "out", "-q", "--jobs", "2", "--threads", threads]
    proc = _start(tmp_path, argv)
    below = _descendants(proc.pid)
    try:
        assert len(_living(below)) >= 2, below  # the workers are there
        proc.kill()
        proc.communicate(timeout=30)
        assert _wait_gone(below, 5) == []
    finally:
        for pid in _living(below):
            os.kill(pid, signal.SIGKILL)
    run = _cli(*argv, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert sorted(n for n in os.listdir(tmp_path / "out") if n.endswith(".stl")).__len__() == 12


def test_a_lock_held_by_the_leftovers_of_a_dead_run_is_taken_over(tmp_path):
    from bipcad.io.transactions import LOCK_NAME, Busy, Transaction

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    folder = tmp_path / "out"
    folder.mkdir()
    holder = ("import fcntl, os, sys, time\nfd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)\n"
              "os.pwrite(fd, (sys.argv[2] + '\\n').encode(), 0)\nfcntl.flock(fd, fcntl.LOCK_EX)\n"
              "print('held', flush=True)\ntime.sleep(60)\n")
    for owner, taken in ((os.getppid(), False), (gone.pid, True)):  # a live owner; a dead one
        (folder / LOCK_NAME).unlink(missing_ok=True)
        leftover = subprocess.Popen([sys.executable, "-c", holder, str(folder / LOCK_NAME), str(owner)],
                                    stdout=subprocess.PIPE, text=True)
        try:
            assert leftover.stdout.readline() == "held\n"
            txn = Transaction()
            if taken:
                txn.folder(folder)
                assert (folder / LOCK_NAME).read_text() == f"{os.getpid()}\n"
                txn.abort()
                assert not (folder / LOCK_NAME).exists()
            else:
                with pytest.raises(Busy, match=f"pid {owner}"):
                    txn.folder(folder)
                txn.abort()
        finally:
            leftover.kill()
            leftover.wait()


# ------------------------------------------------------------ bipcad edit
MODEL = '''
from bipcad import shapes


def controls(size: float = 1.0):
    return [shapes.box((size, size, size)), shapes.box((1, 2, 1), center=(4.0, 0, 0))]
'''


def test_a_save_right_after_the_address_is_printed_is_built(tmp_path):
    model = tmp_path / "model.py"
    model.write_text(MODEL)
    bipcad = os.path.join(os.path.dirname(sys.executable), "bipcad")
    log = tmp_path / "server.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([bipcad, "edit", str(model), "--port", "0"], stdout=subprocess.PIPE,
                                stderr=err, text=True, cwd=tmp_path)
        try:
            line = proc.stdout.readline()
            assert "?token=" in line, (line, log.read_text())
            tmp = tmp_path / "model.py.tmp"  # saved as editors do: a new file renamed over the old one
            tmp.write_text(MODEL.replace("size: float = 1.0", "size: float = 2.0"))
            os.replace(tmp, model)
            end = time.monotonic() + 30
            while log.read_text().count("built in") < 2 and time.monotonic() < end:
                time.sleep(0.1)
            text = log.read_text()
            assert text.count("built in") == 2 and "model.py changed: rebuilding" in text, text
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


# ------------------------------------------------ stopping a --jobs run
def _stopped_cleanly(tmp_path, proc, below, seconds=30):
    """The run ended by SIGTERM within ``seconds``, one line said so, nothing is left."""
    try:
        out, err = proc.communicate(timeout=seconds)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"the run did not end within {seconds} s: {proc.communicate()}")
    assert proc.returncode == 128 + signal.SIGTERM, (out, err)
    assert "Traceback" not in err, err
    assert "bipcad: error: stopped by SIGTERM; nothing was written" in err, err
    assert _wait_gone(below, 5) == []
    left = [os.path.join(r, n) for r, ds, fs in os.walk(tmp_path) for n in ds + fs if n.startswith(".bipcad")]
    assert left == []  # no staging, no lock
    assert not (tmp_path / "out").exists()  # the folder the run made is gone again
    return err


@pytest.mark.parametrize("attempt", range(3))
def test_a_group_sigterm_ends_a_jobs_run_in_bounded_time(tmp_path, boxes, attempt):
    argv = ["morph", *boxes, "-t", "0:1:12", "-o", "out", "-q", "--jobs", "2", "--format", "3mf"]
    proc = _start(tmp_path, argv, start_new_session=True)
    below = _descendants(proc.pid)
    try:
        assert len(_living(below)) >= 2, below
        time.sleep(0.1 * attempt)
        os.killpg(proc.pid, signal.SIGTERM)
        _stopped_cleanly(tmp_path, proc, below)
    finally:
        for pid in _living(below):
            os.kill(pid, signal.SIGKILL)


def test_a_stopped_worker_is_ended_and_named(tmp_path, boxes):
    argv = ["morph", *boxes, "-t", "0:1:12", "-o", "out", "-q", "--jobs", "2"]
    proc = _start(tmp_path, argv)
    below = _descendants(proc.pid)
    try:
        workers = [p for p in _living(below) if "resource_tracker" not in open(f"/proc/{p}/cmdline").read()]
        assert workers, below
        os.kill(workers[0], signal.SIGSTOP)  # a worker that will never read its next task
        proc.terminate()
        err = _stopped_cleanly(tmp_path, proc, below)  # it ends although the worker never reads (no clock)
        notes = [line for line in err.splitlines() if line.startswith("bipcad: note: stopped")]
        assert len(notes) == 1 and str(workers[0]) in notes[0], err
    finally:
        for pid in _living(below):
            os.kill(pid, signal.SIGKILL)


# ------------------------------------------------------ a faulty openscad
FAKES = {  # each a fake ``openscad`` put first on PATH
    "garbage": 'while [ $# -gt 0 ]; do [ "$1" = -o ] && out=$2; shift; done\n'
               'printf "solid junk\\nnot an stl at all" > "$out"\nexit 0\n',
    "hangs": 'sleep 120 &\necho $! > "$FAKE_PIDS"\nwait\n',
    "grows": 'exec "$PYTHON" -c "x = [bytearray(50 * 2**20) for _ in range(30)]"\n',  # 1.5 GB at most
}


@pytest.mark.parametrize("fake, setting, message", [
    ("garbage", {}, "openscad reported success but wrote an STL that cannot be read"),
    ("hangs", {"BIPCAD_OPENSCAD_TIMEOUT": "2"}, "openscad did not finish within 2 s; simplify the model "
                                                "(a lower $fn) or allow more with BIPCAD_OPENSCAD_TIMEOUT="),
    ("grows", {"BIPCAD_OPENSCAD_MEMORY": "300"}, "most likely at its 300 MB memory limit; simplify the model "
                                                 "(a lower $fn) or allow more with BIPCAD_OPENSCAD_MEMORY="),
    ("garbage", {"BIPCAD_OPENSCAD_TIMEOUT": "soon"}, "BIPCAD_OPENSCAD_TIMEOUT='soon': expected a positive number"),
])
def test_a_faulty_openscad_is_one_line_in_bounded_time(tmp_path, boxes, fake, setting, message):
    (tmp_path / "bin").mkdir()
    exe = tmp_path / "bin" / "openscad"
    exe.write_text("#!/bin/sh\n" + FAKES[fake])
    exe.chmod(0o755)
    (tmp_path / "part.scad").write_text("sphere(1, $fn = 20000);\n")
    pids = tmp_path / "pids"
    env = dict(os.environ, PATH=f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}", PYTHON=sys.executable,
               FAKE_PIDS=str(pids), **setting)
    # bounded: the hanging fake sleeps 120 s, past _cli's timeout; the message says which limit stopped it
    run = _cli("morph", "part.scad", boxes[0], "-t", "0:1:3", "-o", "out", "-q", cwd=tmp_path, env=env, timeout=60)
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipcad: error: "), run.stderr
    assert message in lines[0] and ("part.scad" in lines[0] or "BIPCAD_" in lines[0]), lines[0]
    if pids.exists():  # what the hanging openscad started was ended with it
        assert _wait_gone([int(pids.read_text())], 5) == []
    assert not (tmp_path / "out").exists()
