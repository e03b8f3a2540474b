"""README.md works as written: every ``ahrs-viz`` command of its ```sh blocks, in order, in a fresh folder.

The commands are read from README.md at test time, so the test checks whatever the README says today.
They run from a folder laid out like the clone's root (its files linked, ``recordings/`` a real folder
so a live session's default recording lands in the test's folder) with ``../shared`` beside it where
the data is. An ``ahrs-viz`` on PATH runs the package under test.

- a dashboard command (``demo``, ``replay``, ``live`` without ``--headless``: any command with
  ``--no-browser``) gets ``--no-browser`` and, without ``--port``, ``--port 0`` (any free port, so
  parallel runs never meet), must serve its page, and is stopped with Ctrl-C (SIGINT) once it served:
  exit status 0; a ``live`` is left running until its recording holds a few seconds, so that what
  it records is there for the commands after it;
- a command ending in ``&`` starts as a shell starts a background job (SIGINT ignored) and runs until
  the end, then is stopped with Ctrl-C like the rest: that must stop it (exit status 0);
- any other command must end with exit status 0 (and no traceback); it runs in the test's process,
  through ``ahrs_viz.cli.main``, what the ``ahrs-viz`` script calls;
- a command whose input is absent (``../shared`` not placed, or made by a command that was skipped)
  is skipped, and the test then skips naming each one and why, after running all the others.

Lines that are not ``ahrs-viz`` commands (installing, fetching the data) are not run.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from cli_proc import Cli, main_in_process
from shared_data import HOW_TO, ROOT, SHARED

README = ROOT / "README.md"
LIVE_RECORDED_S = 6.0  # a live session runs until its recording holds this long: the README's cuts fit in it
LIVE_TIMEOUT_S = 120.0
SERVE_TIMEOUT_S = 240.0  # a replay decodes and filters its whole file before it serves
OUTPUT_OPTIONS = ("--output", "-o", "--record", "--link")
NOT_LINKED = {
    ".git",
    ".venv",
    "venv",
    "ahrs_viz",
    "recordings",
    "build",
    "dist",
    ".pytest_cache",
    "__pycache__",
    ".mypy_cache",
    ".ruff_cache",
}


@dataclass
class Command:
    line: int  # README.md's line number
    argv: list[str]  # after "ahrs-viz"
    background: bool = False
    text: str = field(default="")

    def outputs(self) -> list[str]:
        return [self.argv[i + 1] for i, a in enumerate(self.argv[:-1]) if a in OUTPUT_OPTIONS]


def readme_commands(text: str) -> list[Command]:
    """The ``ahrs-viz`` commands of the ```sh blocks, in order: one per line, or per ``&&`` part."""
    out: list[Command] = []
    in_sh = False
    pending, start = "", 0
    for n, raw in enumerate(text.splitlines(), 1):
        stripped = raw.strip()
        if stripped.startswith("```"):
            in_sh = not in_sh and stripped[3:].strip() in ("sh", "bash", "shell", "console")
            continue
        if not in_sh:
            continue
        if not pending:
            start = n
        if stripped.endswith("\\"):  # a continued line
            pending += stripped[:-1] + " "
            continue
        line, pending = pending + stripped, ""
        tokens = shlex.split(line, comments=True)
        parts: list[list[str]] = [[]]
        for tok in tokens:
            if tok in ("&&", ";"):
                parts.append([])
            else:
                parts[-1].append(tok)
        for part in parts:
            if not part or part[0] != "ahrs-viz":
                continue
            background = part[-1] == "&"
            argv = part[1:-1] if background else part[1:]
            out.append(Command(start, argv, background, shlex.join(["ahrs-viz", *argv]) + (" &" if background else "")))
    return out


def dashboard_commands() -> set[str]:
    """The subcommands that serve the dashboard (they take --no-browser), from the CLI's own parser."""
    import argparse

    from ahrs_viz.cli import build_parser

    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return {name for name, sp in sub.choices.items() if "--no-browser" in sp._option_string_actions}


def subcommand(argv: list[str]) -> str:
    return argv[0] if argv and not argv[0].startswith("-") else "demo"  # bare ahrs-viz is the demo


def make_clone(tmp: Path) -> tuple[Path, dict]:
    """A folder laid out like the clone's root, ``../shared`` beside it when the data exists, and the
    environment whose PATH has an ``ahrs-viz`` that runs this checkout's package."""
    clone = tmp / "clone"
    clone.mkdir()
    for p in ROOT.iterdir():
        if p.name not in NOT_LINKED:
            (clone / p.name).symlink_to(p, target_is_directory=p.is_dir())
    (clone / "recordings").mkdir()
    for p in (ROOT / "recordings").iterdir():
        (clone / "recordings" / p.name).symlink_to(p)
    if SHARED.is_dir():
        (tmp / "shared").symlink_to(SHARED.resolve(), target_is_directory=True)
    bin_dir = tmp / "bin"
    bin_dir.mkdir()
    shim = bin_dir / "ahrs-viz"
    shim.write_text(f'#!/bin/sh\nexec {shlex.quote(sys.executable)} -m ahrs_viz "$@"\n')
    shim.chmod(0o755)
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}", PYTHONUNBUFFERED="1")
    pkg_root = str(Path(__import__("ahrs_viz").__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(x for x in (pkg_root, os.environ.get("PYTHONPATH")) if x)
    return clone, env


def absent_input(cmd: Command, cwd: Path, missing: set[str]) -> str | None:
    """Why ``cmd`` cannot run here, or None: an input under ../shared not placed, or one a skipped
    command would have made."""
    outs = set(cmd.outputs())
    for a in cmd.argv:
        if a in missing and a not in outs:
            return f"needs {a}, made by a command skipped before"
        for candidate in (a, a.split("=", 1)[-1]):
            if candidate.startswith("../") and not (cwd / candidate).exists():
                return f"needs {candidate}, absent ({HOW_TO})"
    return None


def run_in_process(cmd: Command, cwd: Path) -> tuple[int, str]:
    """``ahrs-viz ARGV`` from ``cwd`` in this process (tests/cli_proc.py; a fresh interpreter for each
    would add seconds of imports apiece): (exit status, stderr)."""
    r = main_in_process(*cmd.argv, cwd=cwd)
    return r.returncode, r.stderr


def recorded_s(path: Path) -> float:
    """The host time (s since its start) of a recording's last whole entry; 0 before the first."""
    try:
        tail = path.read_bytes()[-4096:]
    except FileNotFoundError:
        return 0.0
    for line in reversed(tail.split(b"\n")[:-1]):  # (the last part: a line being written)
        head = line.split(b" ", 1)[0]
        if not line.startswith(b"#") and head.replace(b".", b"", 1).isdigit():
            return float(head)
    return 0.0


def wait_recorded(cmd: Command, cwd: Path, c: Cli) -> None:
    """Until the live session's ``--record`` file holds LIVE_RECORDED_S of lines, or (without one) as long."""
    argv = cmd.argv
    record = argv[argv.index("--record") + 1] if "--record" in argv[:-1] else None
    if record is None:
        time.sleep(LIVE_RECORDED_S)
        return
    deadline = time.monotonic() + LIVE_TIMEOUT_S
    while recorded_s(cwd / record) < LIVE_RECORDED_S:
        assert c.proc.poll() is None and time.monotonic() < deadline, (
            f"README.md:{cmd.line}: `{cmd.text}` recorded {recorded_s(cwd / record):.1f} s:\n{c.stderr[-3000:]}"
        )
        time.sleep(0.1)


def serve(cmd: Command, cwd: Path, env: dict) -> None:
    argv = list(cmd.argv)
    if "--no-browser" not in argv:
        argv.append("--no-browser")
    if not any(a == "--port" or a.startswith("--port=") for a in argv):
        argv += ["--port", "0"]
    with Cli(*argv, cwd=cwd, env=env) as c:
        url = c.url(timeout=SERVE_TIMEOUT_S)
        with urllib.request.urlopen(url, timeout=60) as r:
            assert r.status == 200 and b"<html" in r.read(4096).lower(), f"README.md:{cmd.line}: {url}"
        if subcommand(argv) == "live":
            wait_recorded(cmd, cwd, c)
        assert c.proc.poll() is None, f"README.md:{cmd.line}: `{cmd.text}` ended by itself:\n{c.stderr[-3000:]}"
        rc = c.stop(signal.SIGINT, timeout=60)
        assert rc == 0, f"README.md:{cmd.line}: `{cmd.text}` exit status {rc} on Ctrl-C:\n{c.stderr[-3000:]}"
        assert "Traceback" not in c.stderr, c.stderr


def start_background(cmd: Command, cwd: Path, env: dict) -> subprocess.Popen:
    """As ``cmd &`` in a shell script: SIGINT ignored, stdout and stderr to a file."""
    log = open(cwd.parent / f"background-{cmd.line}.log", "w+")  # noqa: SIM115 (closed in stop_background)
    # what sh does to `cmd &` without job control: the job inherits SIGINT ignored
    proc = subprocess.Popen(
        ["sh", "-c", 'trap "" INT; exec ahrs-viz "$@"', "sh", *cmd.argv],
        cwd=cwd,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=subprocess.STDOUT,
        text=True,
    )
    proc.log = log  # type: ignore[attr-defined]
    links = [cmd.argv[i + 1] for i, a in enumerate(cmd.argv[:-1]) if a == "--link"]
    if links:  # a fake board: ready once its link is there
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline and not all((cwd / p).exists() for p in links):
            time.sleep(0.1)
    else:
        time.sleep(3.0)
    assert proc.poll() is None, f"README.md:{cmd.line}: `{cmd.text}` ended: {read_log(proc)}"
    return proc


def read_log(proc) -> str:
    proc.log.flush()
    proc.log.seek(0)
    return proc.log.read()[-3000:]


def stop_background(cmd: Command, proc: subprocess.Popen) -> None:
    try:
        assert proc.poll() is None, f"README.md:{cmd.line}: `{cmd.text}` ended early: {read_log(proc)}"
        proc.send_signal(signal.SIGINT)  # Ctrl-C: must stop it although the shell had it ignore SIGINT
        try:
            rc = proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
            raise AssertionError(f"README.md:{cmd.line}: `{cmd.text}` did not stop on Ctrl-C") from None
        assert rc == 0, f"README.md:{cmd.line}: `{cmd.text}` exit status {rc}: {read_log(proc)}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        proc.log.close()


def test_readme_parser_finds_commands_blocks_and_background_jobs():
    lines = [
        "```sh",
        "python3 -m venv .venv && ahrs-viz  # the demo",
        "```",
        "```",
        "ahrs-viz not-a-shell-block",
        "```",
        "```sh",
        "ahrs-viz fake-device --link b &   # bg",
        "ahrs-viz eval 'a b.csv' \\",
        "  --json",
        "git clone x",
        "```",
    ]
    text = "\n".join(lines)
    got = [(c.line, c.argv, c.background) for c in readme_commands(text)]
    assert got == [(2, [], False), (8, ["fake-device", "--link", "b"], True), (9, ["eval", "a b.csv", "--json"], False)]


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_every_readme_command_runs_as_written_in_order(tmp_path):
    commands = readme_commands(README.read_text(encoding="utf-8"))
    assert len(commands) >= 10, "README.md has lost its ```sh examples"
    dashboards = dashboard_commands()
    cwd, env = make_clone(tmp_path)
    skipped: list[str] = []
    missing: set[str] = set()
    background: list[tuple[Command, subprocess.Popen]] = []
    try:
        for cmd in commands:
            why = absent_input(cmd, cwd, missing)
            if why:
                skipped.append(f"README.md:{cmd.line} `{cmd.text}`: {why}")
                missing.update(cmd.outputs())
                continue
            if cmd.background:
                background.append((cmd, start_background(cmd, cwd, env)))
            elif (
                subcommand(cmd.argv) in dashboards
                and "--headless" not in cmd.argv
                and not {"-h", "--help", "--list"} & set(cmd.argv)
            ):
                serve(cmd, cwd, env)
            else:
                rc, err = run_in_process(cmd, cwd)
                assert rc == 0, f"README.md:{cmd.line}: `{cmd.text}` exit status {rc}:\n{err[-3000:]}"
    finally:
        while background:
            stop_background(*background.pop())
    if skipped:
        pytest.skip(
            f"ran {len(commands) - len(skipped)} README commands; skipped {len(skipped)}:\n" + "\n".join(skipped)
        )


def test_readme_says_where_the_test_data_comes_from():
    """The skips point at README.md's "Test data": it must name BROAD's public source and its licence."""
    text = README.read_text(encoding="utf-8")
    m = re.search(r"^### Test data$(.*?)^##", text, re.DOTALL | re.MULTILINE)
    assert m, "README.md has no '### Test data' section"
    assert "github.com/dlaidig/broad" in m.group(1) and "CC BY 4.0" in m.group(1)
