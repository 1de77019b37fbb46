"""tools/system-deps.sh never breaks the quickstart's `&&` chain."""

import os
import pathlib
import shutil
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _run(tmp_path, **tools):
    """The script on a PATH holding only grep, an ldconfig that finds no EGL, and `tools`
    (name -> shell body)."""
    fake = tmp_path / "bin"
    fake.mkdir()
    os.symlink(shutil.which("grep"), fake / "grep")
    for name, body in {"ldconfig": "exit 0", **tools}.items():
        (fake / name).write_text(f"#!/bin/sh\n{body}\n")
        (fake / name).chmod(0o755)
    return subprocess.run(["/bin/sh", str(ROOT / "tools/system-deps.sh")],
                          env={"PATH": str(fake)}, capture_output=True, text=True, timeout=60)


def test_without_apt_get_it_says_so_in_one_line_and_exits_0(tmp_path):
    done = _run(tmp_path)
    assert done.returncode == 0 and done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "no apt-get" in lines[0]


def test_without_root_or_sudo_it_says_so_in_one_line_and_exits_0(tmp_path):
    done = _run(tmp_path, **{"apt-get": "exit 1", "id": "echo 1000"})
    assert done.returncode == 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "not root and no sudo" in lines[0]


def test_a_failed_install_is_one_line_and_exits_0(tmp_path):
    done = _run(tmp_path, **{"apt-get": "exit 1", "id": "echo 0"})
    assert done.returncode == 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "failed" in lines[0]
