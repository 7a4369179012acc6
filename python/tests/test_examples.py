"""The examples run (shortened) and write their plots."""
import os
import subprocess
import sys

import pytest

EXAMPLES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples")


@pytest.mark.parametrize("script,args", [
    ("solve_mpc_qp.py", []),
    ("pendulum_epc.py", ["--duration", "2"]),
    ("compare_variants.py", ["--duration", "2"]),
])
def test_example_runs(tmp_path, script, args):
    out = tmp_path / "plot.png"
    extra = [] if script == "solve_mpc_qp.py" else ["--out", str(out)]
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, os.path.join(EXAMPLES, script), *args, *extra],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    if extra:
        assert out.stat().st_size > 10_000
    else:
        assert "solved" in p.stdout
