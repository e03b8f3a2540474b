"""The real CLI in a subprocess, for tests that must never hang; or in the test's own process.

``main_in_process`` runs a command through ``ahrs_viz.cli.main``, what the ``ahrs-viz`` script calls:
the choice for a test of what a command prints, writes or returns (a subprocess adds most of a second
of interpreter, numpy and numba imports apiece). A subprocess is for what only a process shows: exit
statuses as the shell sees them, signals, a server to stop, the interpreter's start.

Its stdout and stderr are read by two threads into lists, so the process never blocks on a full pipe
and a test never blocks on a ``readline`` (a suite once hung 12 minutes there): every wait has a
deadline and fails with what the process printed so far. Leaving the ``with`` block kills the process
if it is still running.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import signal
import subprocess
import sys
import threading
import time
import warnings


def run_cli(*args, timeout: float = 120.0, cwd=None, env=None) -> subprocess.CompletedProcess:
    """``ahrs-viz ARGS`` to its end (at most ``timeout`` s, then it is killed and the test fails)."""
    return subprocess.run(
        [sys.executable, "-m", "ahrs_viz", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=env,
    )


def main_in_process(*args, cwd=None) -> subprocess.CompletedProcess:
    """``ahrs-viz ARGS`` (from ``cwd``) through ``ahrs_viz.cli.main`` in this process, its stdout and
    stderr captured: the exit status, output and error line a user sees. A traceback is raised into
    the test, as it would end the command; warnings and log records go to stderr, as the program's."""
    from ahrs_viz import cli

    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    # the records the program's own handler would print (cli.main's basicConfig adds none in a test:
    # pytest's handler is on the root logger already)
    handler = logging.StreamHandler(err)
    handler.setLevel(logging.INFO if {"-v", "--verbose"} & set(argv) else logging.WARNING)
    handler.setFormatter(logging.Formatter(f"{cli.PROG}: %(levelname)s: %(message)s"))
    root = logging.getLogger()
    root.addHandler(handler)
    here = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        with (
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.resetwarnings()  # what a user's interpreter prints: Python's default filters
            warnings.simplefilter("default")
            for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
                warnings.simplefilter("ignore", category)
            try:
                rc = cli.main(argv)
            except SystemExit as e:  # argparse's --help and --version
                rc = e.code if isinstance(e.code, int) else 1
    finally:
        root.removeHandler(handler)
        os.chdir(here)
    for m in caught:  # on stderr, where the interpreter writes them
        err.write(warnings.formatwarning(m.message, m.category, m.filename, m.lineno, m.line))
    return subprocess.CompletedProcess(["ahrs-viz", *argv], rc, out.getvalue(), err.getvalue())


class Cli:
    def __init__(self, *args, cwd=None, env=None) -> None:
        env = dict(os.environ if env is None else env, PYTHONUNBUFFERED="1")
        self.args = [str(a) for a in args]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "ahrs_viz", *self.args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
            env=env,
            cwd=cwd,
        )
        self.out: list[str] = []
        self.err: list[str] = []
        self._cond = threading.Condition()
        self._readers = [
            threading.Thread(target=self._read, args=(s, lst), daemon=True)
            for s, lst in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))
        ]
        for r in self._readers:
            r.start()

    def _read(self, stream, lines: list[str]) -> None:
        for line in stream:
            with self._cond:
                lines.append(line)
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    # -- reading

    @property
    def stdout(self) -> str:
        with self._cond:
            return "".join(self.out)

    @property
    def stderr(self) -> str:
        with self._cond:
            return "".join(self.err)

    def wait_for(self, pred, timeout: float = 30.0, stream: str = "out", start: int = 0) -> str:
        """The first line (from index ``start``) of stdout (or ``stream="err"``) for which ``pred(line)``
        is true; fails when the deadline passes or the process ends without one."""
        lines = self.out if stream == "out" else self.err
        deadline = time.monotonic() + timeout
        i = start
        with self._cond:
            while True:
                while i < len(lines):
                    if pred(lines[i]):
                        return lines[i]
                    i += 1
                if self.proc.poll() is not None and not any(r.is_alive() for r in self._readers):
                    break
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(min(left, 0.2))
        raise AssertionError(
            f"ahrs-viz {' '.join(self.args)}: no such line within {timeout} s "
            f"(exit status {self.proc.poll()});\nstdout: {self.stdout[-3000:]}\n"
            f"stderr: {self.stderr[-3000:]}"
        )

    def wait_for_text(self, text: str, timeout: float = 30.0, stream: str = "out") -> str:
        return self.wait_for(lambda line: text in line, timeout, stream)

    def url(self, timeout: float = 60.0) -> str:
        """The dashboard URL the command prints."""
        line = self.wait_for_text("dashboard at http", timeout)
        return line.split("dashboard at ")[1].split()[0]

    # -- ending

    def stop(self, sig=signal.SIGINT, timeout: float = 15.0) -> int:
        """Send ``sig`` and wait for the exit status; a process that does not end is killed (and fails)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def wait(self, timeout: float = 30.0) -> int:
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(
                f"ahrs-viz {' '.join(self.args)} did not end within {timeout} s;\nstderr: {self.stderr[-3000:]}"
            ) from None
        for r in self._readers:
            r.join(5)
        return rc

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        for r in self._readers:
            r.join(5)

    def __enter__(self) -> Cli:
        return self

    def __exit__(self, *exc) -> None:
        self.kill()
        for s in (self.proc.stdout, self.proc.stderr):
            if s:
                s.close()


def one_line_error(r, *, status: int | None = None) -> str:
    """The error line of a CLI run that failed as a user error should: non-zero exit, one line on
    stderr starting ``ahrs-viz: error:``, no traceback. Returns the line."""
    err = r.stderr if isinstance(r.stderr, str) else r.stderr.decode()
    assert r.returncode != 0, f"exit status 0; stderr: {err}"
    if status is not None:
        assert r.returncode == status, (r.returncode, err)
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("ahrs-viz: error: "), err
    return lines[0]
