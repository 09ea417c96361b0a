"""The README holds exactly two set-up commands, and CI runs the test command verbatim."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def setup_commands():
    text = (ROOT / "README.md").read_text()
    section = text.split("## Set-up on a fresh machine", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```\n(.+?)\n```", section, flags=re.S)


def test_two_setup_commands():
    cmds = setup_commands()
    assert len(cmds) == 2, cmds
    assert "exufinger " in cmds[0] and "pytest" in cmds[1]


def test_ci_runs_readme_test_command_verbatim():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert setup_commands()[1] in ci


def test_ci_runs_it_in_a_fresh_virtual_environment():
    # as a user does: a new venv, activated, before the README command (not this machine's interpreter)
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    command = ci.index(setup_commands()[1])
    venv = next(i for i, line in enumerate(ci) if re.search(r'-m venv "\$venv"$', line))
    activate = next(i for i, line in enumerate(ci) if line.strip() == '. "$venv/bin/activate"')
    assert venv < activate < command
    assert any("mktemp -d" in line and "venv=" in line for line in ci[:venv])


def test_the_readme_lists_every_example_script():
    text = (ROOT / "README.md").read_text()
    examples = text.split("## Examples", 1)[1].split("\n## ", 1)[0]
    scripts = {
        str(p.relative_to(ROOT))
        for p in (ROOT / "examples").rglob("*.py")
        if not p.name.startswith("exufinger_")  # the FMU slave scripts the closed-loop examples pack
    }
    assert scripts and all(f"python {s}" in examples for s in scripts), (sorted(scripts), examples)
