"""tools/timed.py: the wall and CPU time that `make figures` prints per notebook."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "timed.py"

# A child that starts a grandchild; both burn CPU for `busy` seconds of their own process time, and the child
# waits for the grandchild (as a notebook's kernel joins its sweep workers).
BUSY = """
import subprocess, sys, time
def burn(s):
    t = time.process_time()
    while time.process_time() - t < s:
        pass
busy = float(sys.argv[1])
if len(sys.argv) > 2:
    p = subprocess.Popen([sys.executable, "-c", sys.argv[2], str(busy)])
    burn(busy)
    p.wait()
else:
    burn(busy)
sys.exit(int(sys.argv[3]) if len(sys.argv) > 3 else 0)
"""


def _timed(tmp_path: Path, *command: str) -> tuple[int, float, float]:
    out = tmp_path / "t.time"
    code = subprocess.call([sys.executable, str(TOOL), str(out), "--", *command])
    wall, cpu = (float(v) for v in out.read_text().split())
    return code, wall, cpu


def test_cpu_time_counts_the_grandchildren(tmp_path):
    busy = 0.4
    leaf = "import sys, time\nt = time.process_time()\nwhile time.process_time() - t < float(sys.argv[1]): pass"
    start = time.perf_counter()
    code, wall, cpu = _timed(tmp_path, sys.executable, "-c", BUSY, str(busy), leaf)
    elapsed = time.perf_counter() - start
    assert code == 0
    assert cpu >= 2 * busy - 0.05  # the child's and the grandchild's own CPU time, at least
    assert 0 < wall <= elapsed + 0.05


def test_exit_status_is_the_command_s(tmp_path):
    code, _, cpu = _timed(tmp_path, sys.executable, "-c", BUSY, "0.05", "pass", "3")
    assert code == 3
    assert cpu >= 0.05 - 0.02


def test_total_sums_the_cpu_times(tmp_path):
    files = []
    for i, text in enumerate(("12.5 30.2\n", "1.0 4.1\n")):
        f = tmp_path / f"{i}.time"
        f.write_text(text)
        files.append(str(f))
    out = subprocess.run([sys.executable, str(TOOL), "--total", *files], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "34"  # 30.2 + 4.1, in whole seconds


@pytest.mark.parametrize("args", [[], ["only-a-file"], ["file", "not-the-separator", "true"]])
def test_bad_usage_exits_with_2(args):
    out = subprocess.run([sys.executable, str(TOOL), *args], capture_output=True, text=True)
    assert out.returncode == 2
    assert "Usage" in out.stderr
