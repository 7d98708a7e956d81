"""Operator prompts: scripted (--yes) answers, a terminal on a pty, /dev/tty when stdin is piped."""

from __future__ import annotations

import io
import os
import select
import shutil
import subprocess
import sys
import time

import pytest

from seeprobe.devices.operator import (
    Operator,
    OperatorUnavailable,
    ScriptedOperator,
    make_operator,
    parse_answer,
)


def test_parse_answer():
    assert [parse_answer(a) for a in ["\n", "go", "Y", " s ", "skip", "r", "redo", "what"]] == [
        "go", "go", "go", "skip", "skip", "redo", "redo", None]
    with pytest.raises(KeyboardInterrupt):
        parse_answer("q")


def test_scripted_operator_reads_stdin_and_answers_go_at_the_end():
    err = io.StringIO()
    op = make_operator(yes=True, stdin=io.StringIO("\ns\nbanana\nr\n"), stderr=err)
    assert isinstance(op, ScriptedOperator) and not op.interactive
    assert [op.ask(f"trial {i}: place the robot") for i in range(5)] == ["go", "skip", "redo", "go", "go"]
    log = err.getvalue()
    assert "trial 1: place the robot" in log and "--yes: skip" in log and "'banana' not understood" in log


def test_scripted_operator_quit_stops_the_run():
    op = ScriptedOperator(io.StringIO("go\nq\n"), io.StringIO())
    assert op.ask("one") == "go"
    with pytest.raises(KeyboardInterrupt):
        op.ask("two")


def test_interactive_operator_reprompts_and_pauses_live_displays():
    paused = []

    class Pause:
        def __enter__(self):
            paused.append("in")

        def __exit__(self, *exc):
            paused.append("out")

    err = io.StringIO()
    op = Operator(io.StringIO("huh\nr\n\n"), err, pause=Pause, bell=False)
    assert op.ask("left trial 2/20: start the robot, press Enter when it has stopped") == "redo"
    assert op.ask("again") == "go"
    assert paused == ["in", "out", "in", "out"]
    assert err.getvalue().count(">>> left trial 2/20") == 2  # asked again after "huh"
    with pytest.raises(KeyboardInterrupt):  # Ctrl-D
        op.ask("end of input")


def test_no_terminal_is_a_clear_fault(monkeypatch):
    def no_tty(*args, **kwargs):
        raise OSError("no controlling terminal")

    monkeypatch.setattr("seeprobe.devices.operator.open", no_tty, raising=False)
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # not a tty
    with pytest.raises(OperatorUnavailable, match="use --yes"):
        Operator(stderr=io.StringIO()).ask("place the robot")


CHILD = """
import sys
from seeprobe.devices.operator import Operator
op = Operator(bell=False)
answers = [op.ask("place the robot, press Enter when it has stopped") for _ in range(3)]
print(",".join(answers), file=sys.stderr, flush=True)
"""


def _read_until(fd: int, needle: bytes, timeout_s: float = 20.0) -> bytes:
    seen = b""
    deadline = time.monotonic() + timeout_s
    while needle not in seen and time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.1)
        if ready:
            try:
                seen += os.read(fd, 4096)
            except OSError:
                break
    return seen


def _controlling_tty(slave: int):
    def setup():  # like a terminal window or a tmux pane: the pty is the controlling terminal
        import fcntl
        import termios

        os.setsid()
        fcntl.ioctl(slave, termios.TIOCSCTTY, 0)

    return setup


@pytest.mark.parametrize("stdin_is_tty", [True, False])
def test_operator_in_a_terminal_and_with_piped_stdin(stdin_is_tty):
    master, slave = os.openpty()
    try:
        proc = subprocess.Popen(
            [sys.executable, "-c", CHILD],
            stdin=slave if stdin_is_tty else subprocess.PIPE,
            stderr=slave,
            preexec_fn=_controlling_tty(slave),  # noqa: PLW1509 - test helper
        )
        os.close(slave)
        for key in (b"\r", b"s\r", b"r\r"):  # what the Enter key sends through a terminal
            assert b"press Enter" in _read_until(master, b"stop the run]")
            os.write(master, key)
        out = _read_until(master, b"go,skip,redo")
        assert b"go,skip,redo" in out
        assert proc.wait(timeout=20) == 0
    finally:
        os.close(master)


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")
def test_operator_under_tmux(tmp_path):
    """The operator answers in a tmux pane (keys sent with tmux send-keys)."""
    out = tmp_path / "answers.txt"
    script = tmp_path / "child.py"
    script.write_text(CHILD.replace('file=sys.stderr', f'file=open({str(out)!r}, "w")'))
    sock = f"seeprobe-test-{os.getpid()}"
    tmux = ["tmux", "-L", sock]
    env = {**os.environ, "TERM": os.environ.get("TERM", "xterm")}
    subprocess.run([*tmux, "new-session", "-d", "-s", "op", "-x", "160", "-y", "40",
                    f"{sys.executable} {script}"], check=True, env=env)
    try:
        for i, keys in enumerate((["Enter"], ["s", "Enter"], ["r", "Enter"])):
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                pane = subprocess.run([*tmux, "capture-pane", "-p", "-t", "op"], env=env,
                                      capture_output=True, text=True).stdout
                if pane.count(">>> place the robot") > i:
                    break
                time.sleep(0.1)
            assert pane.count(">>> place the robot") > i, pane
            subprocess.run([*tmux, "send-keys", "-t", "op", *keys], check=True, env=env)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (out.exists() and out.read_text().strip()):
            time.sleep(0.1)
        assert out.read_text().strip() == "go,skip,redo"
    finally:
        subprocess.run([*tmux, "kill-server"], env=env, capture_output=True)
