"""A multi-file result is replaced as a whole: an error, a full disk, SIGINT or SIGTERM while a command writes
leaves the previous complete set, no temporary file or folder, and no worker process behind. Signals end a
command with one line (exit 130 for SIGINT, 143 for SIGTERM), never a traceback."""

import json
import multiprocessing
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from exufinger.simulation.files import OutputFolderError, ResultFolder, foreign_entries

TIMEOUT = 120
SWEEP = [
    "sweep",
    "fig5-no-passive",
    "--grid",
    "tendon.FDS.speed=0.03,0.034",
    "--workers",
    "1",
    "--numerics",
    "reference",
]
"""A two-point sweep on the reference numerics: about 1.2 s in all (the runs end after about 0.9 s, then the three
files are written), so that the signal delays of the tests below fall into every phase."""
LONG_RUN = [
    "run", "no-pulleys-1x", "--set", "simulation.step=1e-5", "--set", "simulation.step_control=fixed",
    "--set", "simulation.user_functions=python",
]  # fmt: skip
"""A run of 9 s or more (1.4 s of the finger in fixed 10 us steps, Python user functions): a signal sent in its
first seconds lands during the integration on any machine."""


def leftovers(parent: Path) -> list[str]:
    """Temporary entries a writer may leave beside its target (hidden names)."""
    return sorted(e.name for e in parent.iterdir() if e.name.startswith("."))


def write_set(folder: Path, tag: str, names=("a.csv", "b.json", "c.png")) -> None:
    for name in names:
        (folder / name).write_text(tag)


def tags(folder: Path) -> set[str]:
    return {p.read_text() for p in folder.iterdir() if p.is_file()}


# ---------------------------------------------------------------------------------------------- the folder swap


SIGNAL_INSIDE = """
import os, shutil, signal, sys
from pathlib import Path
from exufinger.simulation import files, interrupts

where, moment = Path(sys.argv[1]), sys.argv[2]
interrupts.install()
target = where / "out"
target.mkdir()
(target / "a.txt").write_text("old")


def with_a_signal(real):
    def call(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)  # the signal arrives in the middle of this step
        return real(*args, **kwargs)

    return call


if moment == "making":
    files.os.chmod = with_a_signal(os.chmod)
elif moment == "swap":
    files._swap_in = with_a_signal(files._swap_in)
else:
    files.shutil.rmtree = with_a_signal(shutil.rmtree)
try:
    with files.ResultFolder(target, ["a.txt"], "test") as folder:
        (folder / "a.txt").write_text("new")
except interrupts.Terminated:
    print("terminated")
"""


@pytest.mark.parametrize("moment", ["making", "swap", "removing"])
def test_a_signal_while_the_folder_is_made_swapped_or_removed_waits_and_leaves_nothing(tmp_path, moment):
    """SIGTERM while the new folder is made, while it is swapped in, or while the old one is removed: the step
    ends first, the signal is raised after it (Terminated), and no temporary folder is left (a signal that
    interrupted the removal left the old set beside the target)."""
    proc = subprocess.run(
        [sys.executable, "-c", SIGNAL_INSIDE, str(tmp_path), moment], capture_output=True, text=True, timeout=TIMEOUT
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "terminated", proc.stdout + proc.stderr
    assert leftovers(tmp_path) == [] and leftovers(tmp_path / "out") == []
    # interrupted while the folder was made: the earlier set stays; later: the new one is in place, whole
    assert (tmp_path / "out" / "a.txt").read_text() == ("old" if moment == "making" else "new")


def test_a_completed_write_replaces_the_whole_folder(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    write_set(target, "old", names=("a.csv", "b.json", "c.png", "d.png"))
    with ResultFolder(target, ("*.csv", "*.json", "*.png"), "test") as folder:
        write_set(folder, "new")
    assert sorted(p.name for p in target.iterdir()) == ["a.csv", "b.json", "c.png"]  # d.png was the old set's
    assert tags(target) == {"new"} and leftovers(tmp_path) == []


@pytest.mark.parametrize("fault", [RuntimeError, KeyboardInterrupt, OSError])
def test_a_write_that_fails_halfway_leaves_the_previous_set(tmp_path, fault):
    target = tmp_path / "out"
    target.mkdir()
    write_set(target, "old")
    with pytest.raises(fault):
        with ResultFolder(target, ("*",), "test") as folder:
            (folder / "a.csv").write_text("new")
            raise fault("disk full")
    assert tags(target) == {"old"} and len(list(target.iterdir())) == 3
    assert leftovers(tmp_path) == []


def test_a_new_folder_appears_only_complete(tmp_path):
    target = tmp_path / "deep" / "out"
    with pytest.raises(RuntimeError):
        with ResultFolder(target, ("*",), "test") as folder:
            write_set(folder, "new")
            assert not target.exists()
            raise RuntimeError
    assert not target.exists() and leftovers(tmp_path / "deep") == []
    with ResultFolder(target, ("*",), "test") as folder:
        write_set(folder, "new")
    assert tags(target) == {"new"}


def test_a_folder_with_other_files_is_refused_before_any_work(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "thesis.tex").write_text("keep me")
    (target / "sweep.csv").write_text("old")
    result = ResultFolder(target, ("sweep.*",), "sweep")
    with pytest.raises(OutputFolderError, match=r"holds files `exufinger sweep` does not write \(thesis.tex\)"):
        with result:
            pytest.fail("entered")
    assert (target / "thesis.tex").read_text() == "keep me" and leftovers(tmp_path) == []
    assert foreign_entries(target, ("sweep.*",)) == ["thesis.tex"]
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputFolderError, match="not a folder"):
        ResultFolder(tmp_path / "file", ("*",), "sweep").check()


def test_another_commands_write_probe_is_not_a_foreign_file(tmp_path):
    """A concurrent command into the same folder checks it is writable with a probe file that exists for an
    instant (CI caught one seen as foreign); a probe-like name below the top, or any other dot file, still is."""
    from exufinger.simulation.files import WRITE_PROBE_PREFIX

    target = tmp_path / "out"
    (target / "runs").mkdir(parents=True)
    (target / "sweep.csv").write_text("old")
    (target / f"{WRITE_PROBE_PREFIX}k2x9a1").write_text("")
    assert foreign_entries(target, ("sweep.*", "runs/*")) == []
    ResultFolder(target, ("sweep.*", "runs/*"), "sweep").check()
    (target / "runs" / f"{WRITE_PROBE_PREFIX}zz").write_text("")
    (target / ".exufinger-notes").write_text("")
    assert foreign_entries(target, ("sweep.*",)) == [".exufinger-notes", "runs/"]


def _writer(target: str, tag: str, rounds: int) -> None:
    for k in range(rounds):
        with ResultFolder(target, ("*",), "test") as folder:
            write_set(folder, f"{tag}-{k}")


def test_concurrent_writers_into_one_folder_leave_one_complete_set(tmp_path):
    target = tmp_path / "out"
    procs = [multiprocessing.Process(target=_writer, args=(str(target), f"w{i}", 20)) for i in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(TIMEOUT)
        assert p.exitcode == 0
    assert len(tags(target)) == 1 and len(list(target.iterdir())) == 3  # one writer's whole set
    assert leftovers(tmp_path) == []


# ---------------------------------------------------------------------------------------------- commands


def start(args, cwd, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "exufinger", *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True, **kw,
    )  # fmt: skip


def finish(proc):
    try:
        out, err = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        code, left = proc.poll(), group_members(proc.pid)  # the command itself, or a child holding its pipes
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"the command did not end after the signal (exit status {code}; its group still has {left})")
    return proc.returncode, out, err


def _processes():
    """(pid, the fields of /proc/PID/stat after the command name) of every process (Linux)."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            yield int(stat.parent.name), stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue


def group_members(pgid: int) -> list[int]:
    """Living processes of process group ``pgid``."""
    return [pid for pid, fields in _processes() if int(fields[2]) == pgid and fields[0] != "Z"]


def children(pid: int) -> list[int]:
    """Processes whose parent is ``pid``."""
    return [child for child, fields in _processes() if int(fields[1]) == pid]


def cpu_seconds(pid: int) -> float:
    """CPU time [s] process ``pid`` has used (Linux /proc; 0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def sweep_record(folder: Path) -> tuple[str, str]:
    """(the design of sweep.json, the first column of sweep.csv): equal when both files are of one run."""
    design = json.loads((folder / "sweep.json").read_text())["rows"]
    csv_rows = (folder / "sweep.csv").read_text().splitlines()[1:]
    return json.dumps([r["tendon.FDS.speed"] for r in design]), json.dumps(
        [float(line.split(",")[1]) for line in csv_rows]
    )


@pytest.fixture(scope="module")
def earlier_sweep(tmp_path_factory):
    """A folder with a complete earlier sweep (other values than SWEEP's)."""
    where = tmp_path_factory.mktemp("earlier")
    args = ["sweep", "fig5-no-passive", "--grid", "tendon.FDS.speed=0.031,0.035", "--workers", "1", "--out", "s"]
    code, _, err = finish(start(args, where))
    assert code == 0, err
    return where / "s"


def copy_folder(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for p in src.iterdir():
        (dst / p.name).write_bytes(p.read_bytes())
    return dst


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("delay", [0.2, 0.5, 0.7, 0.8, 0.9, 1.0, 1.1])
def test_an_interrupted_sweep_leaves_the_earlier_set_and_no_temporary_file(tmp_path, earlier_sweep, sig, delay):
    _interrupted_sweep(tmp_path, earlier_sweep, sig, delay)


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGQUIT], ids=["SIGHUP", "SIGQUIT"])
@pytest.mark.parametrize("delay", [0.5, 0.9])
def test_a_hang_up_or_quit_ends_a_sweep_like_sigterm(tmp_path, earlier_sweep, sig, delay):
    """The terminal closing (SIGHUP) or a quit (SIGQUIT) ends the command as SIGTERM does: one line, exit
    128 + the signal's number, the earlier set kept whole, no temporary file."""
    _interrupted_sweep(tmp_path, earlier_sweep, sig, delay)


def _interrupted_sweep(tmp_path, earlier_sweep, sig, delay):
    target = copy_folder(earlier_sweep, tmp_path / "s")
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    proc = start([*SWEEP, "--out", "s"], tmp_path)
    time.sleep(delay)
    os.killpg(proc.pid, sig)  # the terminal sends SIGINT to the whole group; SIGTERM reaches everyone too
    code, out, err = finish(proc)
    after = {p.name: p.read_bytes() for p in target.iterdir()}
    assert set(after) == set(before)
    first, second = sweep_record(target)
    assert first == second, "a mix of old and new files"  # the json and the csv are of one run
    if code == 0:
        assert first == json.dumps([0.03, 0.034])  # completed: the new set
    else:  # interrupted: the old set, or (a signal during the swap is delivered after it) the new one
        assert code == (130 if sig == signal.SIGINT else 128 + sig), (code, err)
        assert err.strip().splitlines()[-1] in ("exufinger: interrupted", "exufinger: terminated"), err
        assert after == before or first == json.dumps([0.03, 0.034])
    assert "Traceback" not in err, err
    assert leftovers(tmp_path) == [] and leftovers(target) == []


def test_a_sweep_on_a_full_disk_fails_in_one_line_and_keeps_the_earlier_set(tmp_path, earlier_sweep):
    target = copy_folder(earlier_sweep, tmp_path / "s")
    before = {p.name: p.read_bytes() for p in target.iterdir()}

    def small_files():  # writes past 16 kB fail with EFBIG (the plot is larger)
        resource.setrlimit(resource.RLIMIT_FSIZE, (16_000, 16_000))

    code, _, err = finish(start([*SWEEP, "--out", "s"], tmp_path, preexec_fn=small_files))
    assert code == 2 and "File too large" in err and len(err.strip().splitlines()) == 1, err
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    assert leftovers(tmp_path) == [] and leftovers(target) == []


def test_concurrent_sweeps_into_sibling_folders_all_succeed(tmp_path):
    procs = [start([*SWEEP, "--out", f"s{i}"], tmp_path) for i in range(4)]
    for i, proc in enumerate(procs):
        code, _, err = finish(proc)
        assert code == 0, (i, err)
    assert leftovers(tmp_path) == []


def test_concurrent_sweeps_into_one_folder_leave_one_complete_run(tmp_path):
    procs = [start([*SWEEP, "--out", "s"], tmp_path) for _ in range(3)]
    for proc in procs:
        code, _, err = finish(proc)
        assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["sweep.csv", "sweep.json", "sweep.png"]
    first, second = sweep_record(tmp_path / "s")
    assert first == second and leftovers(tmp_path) == []


def test_sweep_refuses_a_folder_with_other_files_before_running(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    t0 = time.perf_counter()
    code, _, err = finish(start([*SWEEP, "--out", "out"], tmp_path))
    assert code == 2 and "holds files `exufinger sweep` does not write (notes.txt)" in err, err
    assert time.perf_counter() - t0 < 10 and (tmp_path / "out" / "notes.txt").read_text() == "mine"


# ---------------------------------------------------------------------------------------------- signals


def test_sigint_during_a_run_is_an_interrupt_not_a_solver_failure(tmp_path):
    proc = start(LONG_RUN, tmp_path)
    time.sleep(1.2)
    os.killpg(proc.pid, signal.SIGINT)
    code, _, err = finish(proc)
    assert code == 130 and err.strip() == "exufinger: interrupted", (code, err)


def test_sigterm_during_a_run_ends_it_in_one_line(tmp_path):
    proc = start([*LONG_RUN, "--out", "o"], tmp_path)
    time.sleep(1.2)
    proc.send_signal(signal.SIGTERM)
    code, _, err = finish(proc)
    assert code == 143 and err.strip() == "exufinger: terminated", (code, err)
    assert not (tmp_path / "o").exists() or leftovers(tmp_path / "o") == []


@pytest.mark.parametrize("delay", [0.1, 0.15, 0.2, 0.3])
def test_sigint_while_the_modules_load_is_one_line(tmp_path, delay):
    # from the first line of exufinger's code on (the interpreter's own start-up, some 40 ms before it, is
    # Python's: a SIGINT there gets Python's traceback)
    proc = start(["list"], tmp_path)
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGINT)
    code, out, err = finish(proc)
    assert "Traceback" not in err, err
    assert code == 0 or (code == 130 and err.strip() == "exufinger: interrupted"), (code, err)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_reproduce_workers_end_with_their_parent(tmp_path, sig):
    proc = start(["reproduce", "--out", "r", "--workers", "2"], tmp_path)
    deadline = time.time() + 30
    workers: list[int] = []
    while time.time() < deadline and len(workers) < 2:
        time.sleep(0.2)
        workers = children(proc.pid)
    assert len(workers) == 2, "the worker pool did not start"
    os.kill(proc.pid, sig)  # the parent only: the workers must follow it
    finish(proc)
    deadline = time.time() + 10
    while time.time() < deadline and any(alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(alive(w) for w in workers), "orphaned workers"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("group", [False, True], ids=["parent", "group"])
def test_sigterm_to_a_parallel_sweep_ends_it_and_its_workers_quietly(tmp_path, group):
    args = [
        "sweep",
        "fig6-passive",
        "--grid",
        "tendon.FDS.speed=0.03:0.04:6",
        "--workers",
        "2",
        "--out",
        "s",
        "--numerics",
        "reference",
        "--set",
        "simulation.step=2e-5",
    ]  # fmt: skip  (the reference numerics at 20 us steps: several seconds per run)
    proc = start(args, tmp_path)
    # the signal lands while both workers compute their first run: a worker killed while it waits for a task
    # holds the pool's queue lock, and Pool.terminate then waits for ever (the watchdog ends that cleanup)
    deadline = time.time() + 30
    workers: list[int] = []
    busy: list[int] = []
    while time.time() < deadline and len(busy) < 2:
        time.sleep(0.1)
        workers = [c for c in children(proc.pid) if alive(c)]
        busy = [w for w in workers if cpu_seconds(w) >= 0.3]
    assert len(busy) >= 2, "the workers did not start their runs"
    if group:
        os.killpg(proc.pid, signal.SIGTERM)
    else:
        proc.send_signal(signal.SIGTERM)
    code, _, err = finish(proc)
    assert code == 143 and err.strip().splitlines()[-1] == "exufinger: terminated", (code, err)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    deadline = time.time() + 10
    while time.time() < deadline and any(alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(alive(w) for w in workers), "orphaned workers"
    assert not (tmp_path / "s").exists() or leftovers(tmp_path / "s") == []
    assert leftovers(tmp_path) == []


FORKS = """
import os, signal, sys, time
from exufinger.simulation import interrupts
interrupts.install()

def fork_sleeper(seconds=30):
    pid = os.fork()
    if pid == 0:
        time.sleep(seconds)
        os._exit(0)
    return pid

print(fork_sleeper(), flush=True)  # dies with this process, which never waits for it
child = os.fork()  # a child's own fork is left alone (exit status 5 passed up)
if child == 0:
    grandchild = os.fork()
    if grandchild == 0:
        os._exit(5)
    os._exit(os.waitpid(grandchild, 0)[1] >> 8)
print(os.waitpid(child, 0)[1] >> 8, flush=True)
try:
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(5)
except interrupts.Terminated:
    pass
after = fork_sleeper(2)  # forked after the interrupt: ends at once
print(os.waitpid(after, 0)[1] >> 8, flush=True)
interrupts.uninstall()
quiet = os.fork()  # the handlers are removed: an ordinary fork
if quiet == 0:
    os._exit(7)
print(os.waitpid(quiet, 0)[1] >> 8, flush=True)
os._exit(0)
"""


def test_a_process_forked_by_the_command_dies_with_it_or_at_once_after_an_interrupt(tmp_path):
    """A pool replaces the workers a signal to the group killed; a fork from one of several threads can hang in
    an inherited lock before the worker's initializer runs. So every fork of the command (while its handlers
    are installed) is asked to die with it, before any other code runs, and one made after an interrupt ends
    at once."""
    proc = subprocess.run(
        [sys.executable, "-c", FORKS], cwd=tmp_path, capture_output=True, text=True, timeout=30, start_new_session=True
    )
    assert proc.returncode == 0, proc.stderr
    sleeper, grandchild, after, quiet = (int(x) for x in proc.stdout.split())
    assert (grandchild, after, quiet) == (5, 1, 7)
    deadline = time.time() + 10
    while time.time() < deadline and alive(sleeper):
        time.sleep(0.05)
    assert not alive(sleeper), "a child of the command outlived it"


@pytest.fixture(scope="module")
def earlier_reproduction(tmp_path_factory):
    """A complete reproduction folder and how long making it took [s]."""
    where = tmp_path_factory.mktemp("earlier-reproduction")
    t0 = time.perf_counter()
    code, _, err = finish(start(["reproduce", "--out", "r"], where))
    assert code == 0, err
    return where / "r", time.perf_counter() - t0


@pytest.mark.slow
@pytest.mark.parametrize("fraction", [0.3, 0.85, 0.95, 1.0])
def test_an_interrupted_reproduce_leaves_the_earlier_report(tmp_path, earlier_reproduction, fraction):
    """SIGTERM at a fraction of a reproduction's duration: the late ones fall into its write phase."""
    source, duration = earlier_reproduction
    shutil.copytree(source, tmp_path / "r")
    before = {p.name: p.read_bytes() for p in (tmp_path / "r").iterdir() if p.is_file()}
    proc = start(["reproduce", "--out", "r"], tmp_path)
    time.sleep(fraction * duration)
    proc.send_signal(signal.SIGTERM)
    code, _, err = finish(proc)
    after = {p.name: p.read_bytes() for p in (tmp_path / "r").iterdir() if p.is_file()}
    assert set(after) == set(before)
    report = (tmp_path / "r" / "REPORT.md").read_text()
    elapsed = json.loads(after["reproduction.json"])["elapsed_s"]
    assert f"in {elapsed:.1f} s." in report, "a mix of old and new files"  # report and record of one run
    # interrupted: the old set, or (a signal during the swap is delivered after it) the new one
    assert code in (0, 143) and "Traceback" not in err, err
    assert leftovers(tmp_path) == [] and leftovers(tmp_path / "r") == []


# ---------------------------------------------------------------------------------------------- fallbacks


def test_without_an_atomic_exchange_the_swap_still_replaces_the_whole_folder(tmp_path, monkeypatch):
    from exufinger.simulation import files

    monkeypatch.setattr(files, "_exchange", lambda a, b: False)  # e.g. macOS, old glibc
    target = tmp_path / "out"
    target.mkdir()
    write_set(target, "old", names=("a.csv", "b.json", "c.png", "d.png"))
    with ResultFolder(target, ("*",), "test") as folder:
        write_set(folder, "new")
    assert tags(target) == {"new"} and sorted(p.name for p in target.iterdir()) == ["a.csv", "b.json", "c.png"]
    assert leftovers(tmp_path) == []


def test_a_failed_second_rename_rolls_back(tmp_path, monkeypatch):
    from exufinger.simulation import files

    monkeypatch.setattr(files, "_exchange", lambda a, b: False)
    target = tmp_path / "out"
    target.mkdir()
    write_set(target, "old")
    real_rename, calls = os.rename, []

    def flaky(a, b):
        calls.append((a, b))
        if len(calls) == 2:  # the new folder onto the target
            raise OSError(5, "I/O error")
        return real_rename(a, b)

    monkeypatch.setattr(files.os, "rename", flaky)
    with pytest.raises(OSError):
        with ResultFolder(target, ("*",), "test") as folder:
            write_set(folder, "new")
    monkeypatch.setattr(files.os, "rename", real_rename)
    assert tags(target) == {"old"} and leftovers(tmp_path) == []


def test_a_mount_point_or_read_only_parent_gets_its_files_replaced_in_place(tmp_path, monkeypatch):
    from exufinger.simulation import files

    monkeypatch.setattr(files, "_sibling_possible", lambda target: False)
    target = tmp_path / "out"
    target.mkdir()
    write_set(target, "old", names=("a.csv", "b.json", "c.png", "d.png"))
    with ResultFolder(target, ("*.csv", "*.json", "*.png"), "test") as folder:
        assert folder.parent == target  # the temporary folder is inside: same file system
        write_set(folder, "new")
    assert tags(target) == {"new"} and sorted(p.name for p in target.iterdir()) == ["a.csv", "b.json", "c.png"]
    assert leftovers(target) == [] and leftovers(tmp_path) == []


def test_a_parameter_error_crosses_process_boundaries_as_itself():
    import pickle

    import exufinger as ef

    err = pickle.loads(pickle.dumps(ef.ParameterError(["a = 1: out of range", "b = 2: unknown"])))
    assert isinstance(err, ef.ParameterError) and err.problems == ["a = 1: out of range", "b = 2: unknown"]
    assert str(err) == "a = 1: out of range; b = 2: unknown"


def test_reproduce_with_workers_reports_a_worker_parameter_error_in_one_line(tmp_path):
    code, _, err = finish(start(["reproduce", "--set", "initial.MCP_deg=85", "--workers", "2", "--out", "r"], tmp_path))
    assert code == 2 and "would stop at t = 0" in err and err.count("\n") == 1, err


def test_a_sweep_point_past_the_stop_angle_is_refused_before_any_run(tmp_path):
    code, _, err = finish(start(["sweep", "fig6-passive", "--grid", "initial.MCP_deg=10,85", "--out", "s"], tmp_path))
    assert code == 2 and "sweep point 1" in err and "would stop at t = 0" in err, err


def test_the_command_line_runs_twice_in_one_process(capsys):
    from exufinger.cli import console, main

    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert main(["list"]) == 0 and main(["list", "--json"]) == 0
        assert signal.getsignal(signal.SIGINT) is saved[signal.SIGINT]  # main leaves the handlers as it found them
        sys.argv = ["exufinger", "list"]
        assert console() == 0 and console() == 0  # (console then ignores signals: the program is ending)
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
    out = capsys.readouterr().out
    assert out.count("baseline-pip-stop") == 4


def test_only_pool_workers_are_treated_as_workers():
    from exufinger.simulation import interrupts

    before = signal.getsignal(signal.SIGINT)
    interrupts.in_worker()  # the test process is no pool worker: nothing changes
    assert signal.getsignal(signal.SIGINT) is before


@pytest.mark.parametrize("second", [signal.SIGINT, signal.SIGTERM], ids=["INT-INT", "INT-TERM"])
def test_two_signals_close_together_are_still_one_line(tmp_path, second):
    """Ctrl-C pressed twice (or Ctrl-C then kill) while the solver runs: one interrupt, never a solver
    failure or a traceback from the cleanup."""
    for delay in (0.6, 0.9):
        proc = start([*LONG_RUN, "--out", "r"], tmp_path)
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(0.0005)
        os.killpg(proc.pid, second)
        code, _, err = finish(proc)
        assert code in (130, 143) and "Traceback" not in err and len(err.strip().splitlines()) == 1, (code, err)
        assert "simulation error" not in err
    assert leftovers(tmp_path) == [] and leftovers(tmp_path / "r") == []


def test_an_interrupted_animation_is_one_line_and_leaves_no_temporary_file(tmp_path):
    args = ["animate", "fig6-passive", "--set", "simulation.t_end=0.3", "--out", "a.gif", "--fps", "10", "--dpi", "40"]
    for delay in (1.0, 1.3):
        proc = start(args, tmp_path)
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGINT)
        code, _, err = finish(proc)
        assert code in (0, 130) and "Traceback" not in err, (code, err)
        assert leftovers(tmp_path) == []
