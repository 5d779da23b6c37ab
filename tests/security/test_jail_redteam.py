"""Red team: the query worker's second wall (kb/jail.py). Even code that got past the allowlist
could not start programs, open sockets, or create or write files."""

from __future__ import annotations

import platform
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.skipif(platform.machine() != "x86_64" or sys.platform != "linux",
                                reason="the seccomp filter is for x86_64 Linux")

PROBE = textwrap.dedent("""
    import os, socket, subprocess, sys
    sys.path.insert(0, sys.argv[1])
    import jail
    out = sys.stdout
    walls = jail.lock_down(512 * 2**20)
    def attempt(name, fn):
        try:
            fn()
            out.write(name + " ALLOWED\\n")
        except Exception as exc:
            out.write(name + " refused " + type(exc).__name__ + "\\n")
    target = sys.argv[2]
    attempt("exec", lambda: os.execv("/bin/true", ["true"]))
    attempt("subprocess", lambda: subprocess.run(["/bin/true"]))
    attempt("fork", lambda: os.fork() or os._exit(0))
    attempt("socket", lambda: socket.socket())
    attempt("create", lambda: open(target, "w"))
    attempt("append", lambda: open("/etc/hostname", "a"))
    attempt("mkdir", lambda: os.mkdir(target + ".d"))
    attempt("unlink", lambda: os.unlink(sys.argv[3]))
    attempt("kill", lambda: os.kill(1, 0))
    attempt("rlimit", lambda: __import__("resource").setrlimit(
        __import__("resource").RLIMIT_AS, (-1, -1)))
    attempt("read", lambda: open("/etc/hostname").read())
    import threading
    t = threading.Thread(target=lambda: None); t.start(); t.join()
    out.write("thread ok\\n")
    out.write("walls " + repr(walls) + "\\n")
    out.flush()
""")


def test_locked_down_process(tmp_path):
    from taskgames.kb import jail

    keep = tmp_path / "keep.txt"
    keep.write_text("x")
    target = tmp_path / "pwned.txt"
    r = subprocess.run([sys.executable, "-c", PROBE, str(jail.__file__).rsplit("/", 1)[0],
                        str(target), str(keep)], capture_output=True, text=True, timeout=60)
    lines = dict(line.split(" ", 1) for line in r.stdout.splitlines())
    for name in ("exec", "subprocess", "fork", "socket", "create", "append", "mkdir",
                 "unlink", "kill", "rlimit"):
        assert lines[name].startswith("refused"), (name, r.stdout, r.stderr)
    assert lines["read"] == "ALLOWED" and lines["thread"] == "ok"
    assert "'seccomp': True" in lines["walls"]
    assert not target.exists() and keep.exists()
