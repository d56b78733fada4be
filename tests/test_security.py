"""Hostile input, round three (issue 30): what an output folder or a web page can make bipcad do.

* The output folder's lock (``.bipcad.lock``) is never followed, truncated or
  written into unless this run made it: a link, a FIFO or a folder there is
  refused with one line (without hanging on the FIFO); a lock left by a run
  that has ended is removed and made anew, so a hard link to a user's file
  there leaves the file as it was.
"""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from bipcad import BipcadError, shapes
from bipcad.io.files import LOCK_NAME, Busy, Transaction

KNOWN = b"the user's file: bipcad must leave these bytes as they are\n"


def _cli(*argv, cwd, timeout=120):
    return subprocess.run([sys.executable, "-m", "bipcad.cli", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def _error_line(run) -> str:
    """The one ``bipcad: error:`` line of a refused run (status 2, no traceback)."""
    assert run.returncode == 2, (run.returncode, run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipcad: error: "), run.stderr
    return lines[0]


@pytest.fixture
def controls(tmp_path):
    """Two convex control files (a run on them is fast)."""
    paths = []
    for i, (size, centre) in enumerate([((2, 1, 1), (4, 0, 0)), ((1, 2, 1), (0, 4, 0))]):
        p = tmp_path / f"box{i}.stl"
        shapes.box(size, center=centre).to_trimesh().export(p)
        paths.append(str(p))
    return paths


# -------------------------------------------------------------------- lock
@pytest.mark.parametrize("dangling", [False, True])
def test_a_symlink_lock_is_refused_and_its_target_left_alone(tmp_path, controls, dangling):
    target = tmp_path / "precious.txt"
    if not dangling:
        target.write_bytes(KNOWN)
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(target, out / LOCK_NAME)
    line = _error_line(_cli("morph", *controls, "-t", "0.5", "-o", out, "-q", cwd=tmp_path))
    assert f"{out / LOCK_NAME} is a symbolic link, not a bipcad lock file; remove it" in line, line
    if dangling:
        assert not os.path.lexists(target)  # nothing made through the link either
    else:
        assert target.read_bytes() == KNOWN
    assert os.path.islink(out / LOCK_NAME) and sorted(os.listdir(out)) == [LOCK_NAME]  # no frame, no staging


def test_a_fifo_lock_is_refused_without_blocking(tmp_path, controls):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / LOCK_NAME)
    run = _cli("morph", *controls, "-t", "0.5", "-o", out, "-q", cwd=tmp_path, timeout=60)  # a hang fails here
    line = _error_line(run)
    assert f"{out / LOCK_NAME} is a named pipe (FIFO), not a bipcad lock file; remove it" in line, line
    assert sorted(os.listdir(out)) == [LOCK_NAME]


def test_a_folder_lock_is_refused(tmp_path):
    (tmp_path / LOCK_NAME).mkdir()
    with Transaction() as txn, pytest.raises(BipcadError, match=r"is a folder, not a bipcad lock file; remove it"):
        txn.folder(tmp_path)
    assert os.listdir(tmp_path) == [LOCK_NAME] and os.listdir(tmp_path / LOCK_NAME) == []


def test_a_stale_lock_is_taken_over_without_writing_into_it(tmp_path, controls):
    """A killed run's lock goes and a new one is made: a hard link to a user's file there is
    only unlinked (the old code truncated the file and wrote its pid into it)."""
    precious = tmp_path / "precious.txt"
    precious.write_bytes(KNOWN)
    out = tmp_path / "out"
    out.mkdir()
    os.link(precious, out / LOCK_NAME)
    run = _cli("morph", *controls, "-t", "0.5", "-o", out, "-q", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert precious.read_bytes() == KNOWN
    assert os.stat(precious).st_nlink == 1  # the link in out/ went with the run's own lock
    assert not os.path.lexists(out / LOCK_NAME) and any(n.endswith(".stl") for n in os.listdir(out))


def test_the_lock_made_holds_this_runs_pid_and_still_refuses_a_second_run(tmp_path):
    (tmp_path / LOCK_NAME).write_text("12345\n")  # a run that has ended
    with Transaction() as first:
        first.folder(tmp_path)
        assert (tmp_path / LOCK_NAME).read_text() == f"{os.getpid()}\n"
        with Transaction() as second, pytest.raises(Busy, match=rf"\(pid {os.getpid()}\) is writing there"):
            second.folder(tmp_path)
        assert (tmp_path / LOCK_NAME).read_text() == f"{os.getpid()}\n"
    assert os.listdir(tmp_path) == []


def test_a_lock_replaced_under_a_run_is_not_removed_by_it(tmp_path):
    other = tmp_path / "other.txt"
    other.write_bytes(KNOWN)
    with Transaction() as txn:
        txn.folder(tmp_path)
        os.replace(tmp_path / LOCK_NAME, tmp_path / "moved")
        os.symlink(other, tmp_path / LOCK_NAME)
    assert os.path.islink(tmp_path / LOCK_NAME) and other.read_bytes() == KNOWN  # not ours: left there

