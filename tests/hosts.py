"""Hosts for the finger FMU outside this test process: the ecos command line (a C++ master), and scratch Python
interpreters that lack some of the packages the FMU needs. Every subprocess has a short timeout and fails fast."""

import os
import shutil
import site
import stat
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

import numpy as np
import pytest

import exufinger as ef

STOP = 0.3
"""End [s] of the runs other masters are compared with fmpy over (the start of the Fig. 6 run)."""
TIMEOUT = 30
"""Seconds any host subprocess may take (a 0.3 s ecos run takes about 0.5 s, a 2 s one 1 s): a hang fails after this."""


def run(cmd, timeout=TIMEOUT, **kwargs):
    """subprocess.run with captured text output; a hang fails the test with what the process printed."""
    try:
        return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, **kwargs)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"{cmd[0]} hung: no exit within {timeout} s\n{exc.stdout or ''}\n{exc.stderr or ''}")


def ecos_executable(tmp_path) -> Path:
    """ecospy's ecos command line (its wheel ships it without the executable bit): a runnable copy."""
    import ecospy

    source = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if sys.platform != "linux" or not source.is_file():
        pytest.skip("needs Linux and ecospy's ecos binary")
    exe = tmp_path / "ecos"
    if not exe.exists():
        shutil.copy(source, exe)
        exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return exe


def bare_home(where: Path, *, threading_at_startup=False) -> Path:
    """A Python home at ``where`` for an embedded interpreter: this Python's standard library (symbolic links)
    and an empty site-packages, so that nothing of this machine's site set-up runs at start-up (its .pth files
    may import threading). ``threading_at_startup``: a .pth there imports threading. Each start appends
    (sys.prefix, whether threading is imported) to ``where/startups.txt``."""
    import sysconfig

    stdlib = Path(sysconfig.get_path("stdlib"))
    lib = where / "lib" / stdlib.name
    lib.mkdir(parents=True)
    for entry in stdlib.iterdir():
        if entry.name != "site-packages":
            (lib / entry.name).symlink_to(entry)
    (lib / "site-packages").mkdir()
    _startup_pth(lib / "site-packages", where, threading_at_startup)
    return where


def _startup_pth(site_packages: Path, where: Path, threading_at_startup: bool, site_dirs=()) -> None:
    """A .pth file in ``site_packages`` that (optionally) imports threading, adds ``site_dirs`` as site
    directories, and appends (sys.prefix, whether threading is imported) to ``where/startups.txt``."""
    lines = ["import threading"] if threading_at_startup else []
    lines += [f"import site; site.addsitedir({str(d)!r})" for d in site_dirs]
    log = where / "startups.txt"
    lines.append(f"import sys; open({str(log)!r}, 'a').write(repr((sys.prefix, 'threading' in sys.modules)) + chr(10))")
    (site_packages / "zz_exufinger_test.pth").write_text("\n".join(lines) + "\n")


def startups(where: Path) -> list[tuple[str, bool]]:
    """(sys.prefix, threading imported) of every start of an interpreter made by :func:`bare_home` or
    :func:`scratch_python` at ``where``."""
    log = where / "startups.txt"
    return [eval(line) for line in log.read_text().splitlines()] if log.is_file() else []


def decoy_python3() -> Path:
    """A folder with a ``python3`` of another installation than this one (Debian's, if there is one; else a
    script that fails), for the PATH of a C++ master: the FMU must not depend on what PATH finds."""
    folder = Path(tempfile.gettempdir()) / "exufinger-decoy-python3"
    folder.mkdir(exist_ok=True)
    link = folder / "python3"
    if not link.exists():
        system = Path("/usr/bin/python3")
        if system.is_file() and system.resolve() != Path(sys.base_prefix, "bin", "python3").resolve():
            link.symlink_to(system)
        else:
            link.write_text("#!/bin/sh\nexit 1\n")
            link.chmod(0o755)
    return folder


def cxx_host_env(fmu, home: Path | None = None) -> dict:
    """The environment ``exufinger fmu host`` prints, as docs/FMU.md says a C++ master needs it (libpython
    preloaded, PYTHONHOME), nothing else (no PYTHONPATH), and a PATH that does not help: a python3 of another
    installation first, no virtual environment on it. With ``home`` (a :func:`bare_home`) the embedded
    Python starts from there instead of the building Python's home."""
    proc = run([sys.executable, "-m", "exufinger", "fmu", "host", fmu])
    if proc.returncode != 0:
        pytest.skip(proc.stderr.strip())
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    printed = dict(line.split("=", 1) for line in proc.stdout.splitlines())
    assert set(printed) == {"LD_PRELOAD", "PYTHONHOME"}, printed
    env.update(printed)
    # FMI 2's embedded Python looks for python3 on PATH, and a venv found there would win over PYTHONHOME
    env["PATH"] = os.pathsep.join(
        [str(decoy_python3())]
        + [d for d in env.get("PATH", "").split(os.pathsep) if d and not (Path(d).parent / "pyvenv.cfg").is_file()]
    )
    if home is not None:
        env["PYTHONHOME"] = str(home)
    return env


def run_ecos(exe, fmu, cwd, stop=0.3, debug=False, home=None, env_of=None):
    """The ecos command line on ``fmu`` at 1 ms steps up to ``stop`` [s] (its CSV removed first), in the
    :func:`cxx_host_env` of ``env_of`` (default: ``fmu``; e.g. the finger inside a container); returns the
    completed process."""
    cmd = [exe, "simulate", "--path", fmu, "--stepSize", "0.001", "--stopTime", stop]
    if debug:
        cmd += ["--debugLogging", "-l", "debug"]
    Path(cwd, f"{Path(fmu).stem}.csv").unlink(missing_ok=True)
    return run(cmd, cwd=cwd, env=cxx_host_env(env_of or fmu, home))


def read_ecos_csv(path, instance="instance"):
    """time and theta_MCP/PIP/DIP [rad] columns of an ecos CSV. Its String columns are read leniently: through
    fmu-manipulation-toolbox's container they can hold stale bytes (the container hands on the finger's string
    pointers after the finger's next getString call, when pythonfmu has released them; docs/FMU.md), commas
    and newlines too. ecos writes them last, after the numbers: each record starts a line with its iteration
    count (0, 1, 2, ...), and a line that does not is the rest of the previous record's strings."""
    lines = Path(path).read_bytes().decode("utf-8", errors="replace").split("\n")
    head = [h.strip() for h in lines[0].split(",")]
    cols = [head.index("time")] + [head.index(f"{instance}::theta_{j}[REAL]") for j in ef.JOINTS]
    assert head[0] == "iterations" and max(cols) < min(i for i, h in enumerate(head) if h.endswith("[STR]")), head
    records = []
    for line in lines[1:]:
        fields = line.split(",")
        if len(fields) > max(cols) and fields[0].strip() == str(len(records)):
            records.append([float(fields[c]) for c in cols])
    return np.array(records)


def package_farm(where: Path, hide=()) -> Path:
    """A folder at ``where`` with this test environment's site-packages (symbolic links), except the top-level
    entries whose names start with one of ``hide`` (e.g. 'exufinger' and '__editable__': no exufinger)."""
    where.mkdir(parents=True)
    for sp in site.getsitepackages():
        for entry in Path(sp).iterdir():
            if not entry.name.startswith(tuple(hide)) and not (where / entry.name).exists():
                (where / entry.name).symlink_to(entry)
    return where


def scratch_python(where: Path, *, threading_at_startup=False, site_dirs=()) -> Path:
    """A new virtual environment at ``where`` (no pip) and its python. ``threading_at_startup``: a .pth
    file imports threading when the interpreter starts (as some site set-ups do); ``site_dirs`` (e.g. a
    :func:`package_farm`) are added as site directories at start-up. Each start appends (sys.prefix, whether
    threading is imported) to ``where/startups.txt``."""
    venv.EnvBuilder(with_pip=False, symlinks=True).create(where)
    python = where / "bin" / "python"
    purelib = Path(run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    _startup_pth(purelib, where, threading_at_startup, site_dirs)
    return python


def stranded(fmu, dst, site_dirs=("/nonexistent/exufinger-build/site-packages",)) -> Path:
    """A copy of ``fmu`` whose recorded build environment is ``site_dirs`` (by default one that no longer
    exists: the FMU moved to another machine)."""
    from fmi_slave import repack

    def edit(rec):
        rec["site_dirs"], rec["paths"] = [str(d) for d in site_dirs], []
        return rec

    return repack(fmu, dst, edit_record=edit)


HIDE = {"exufinger": ("exufinger", "__editable__", "_exufinger"), "exudyn": ("exudyn",), "numpy": ("numpy",)}
"""Missing package -> the site-packages entries a scratch host lacks."""


def host_without(tmp_path, fmu, missing):
    """(python, home, fmu): a scratch Python, a bare Python home for an embedded interpreter, and a copy of
    ``fmu`` whose recorded build environment are this environment's packages without ``missing``; the FMU
    logs what it could not load."""
    farm = package_farm(tmp_path / "packages", hide=HIDE[missing])
    python = scratch_python(tmp_path / "venv", site_dirs=[farm])
    check = run([python, "-c", f"import {missing}"])
    assert check.returncode != 0  # the host really lacks it
    return python, bare_home(tmp_path / "home"), stranded(fmu, tmp_path / "stranded.fmu", site_dirs=[farm])
