"""Ctrl-C during a database build (Alg. 6.1) started from Python (issue 29 item 11): the build
polls for a signal every few dozen simulated steps, so KeyboardInterrupt is raised soon after
SIGINT instead of once the whole build has run, and no database comes back.

Each build runs in a child process that is sent SIGINT once the build's progress line shows it
is under way. The builds asked for are far longer than the tests' time-outs (millions of
branches): a child that ignored the signal until its build ended would time out."""

import os
import signal
import subprocess
import sys
import textwrap

CHILD_PRELUDE = textwrap.dedent("""
    import sys
    import numpy as np
    import epc

    DT = 0.05
    MPC = dict(dt=DT, u_lower=[-1.0], u_upper=[1.0], state_bounds=[(1, -1.0, 1.0)])
    ENDLESS = {"sample_lower": [-1.5, -1.0], "sample_upper": [1.5, 1.0], "segment_s": 3.0,
               "consecutive_covered": 10**9, "max_branches": 10**7, "threads": 2, "seed": 4,
               "progress": True}
    # The model counts its calls and says when it has made READY of them: the parent sends
    # SIGINT on reading that, so every call counted after READY may have come after the signal.
    READY = 20000
    calls = 0
    def cart(x, u):
        global calls
        calls += 1
        if calls == READY:
            sys.stdout.write("ready\\n")  # one write: the main thread may print meanwhile
            sys.stdout.flush()
        return np.array([x[1], u[0] - 0.4 * x[1] * abs(x[1]) - 0.5 * x[0] ** 3])
""")


def _interrupt(build_call, ready, timeout_s=120):
    """Runs `build_call` in a child and sends it SIGINT once it wrote `ready` (to stderr, where
    the build's progress goes, or stdout); the child's last line, its stderr and exit code."""
    script = CHILD_PRELUDE + textwrap.dedent(f"""
        try:
            nmpc = {build_call}
            print("finished", nmpc.database_size, flush=True)
        except KeyboardInterrupt:
            print("interrupted", READY, calls, flush=True)
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, env=os.environ.copy())
    try:
        seen = b""
        stream = child.stderr if ready == b"explicit-build:" else child.stdout
        while ready not in seen:
            chunk = os.read(stream.fileno(), 256)
            assert chunk, "the child ended before its build was under way: " + \
                child.stderr.read().decode()
            seen += chunk
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=timeout_s)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    if stream is child.stdout:
        out = seen + out
    reports = [line for line in out.decode().splitlines()
               if line.startswith(("interrupted", "finished"))]
    return (reports[-1] if reports else out.decode()), err.decode(), child.returncode


def test_a_linear_build_raises_keyboard_interrupt():
    out, err, code = _interrupt(
        "epc.ExplicitNmpc.build(np.array([[1.0, DT], [0.0, 1.0]]), "
        "np.array([[0.5 * DT * DT], [DT]]), None, [10.0, 1.0], [0.1], 10, build=ENDLESS, **MPC)",
        b"explicit-build:")
    assert code == 0, err
    assert out.startswith("interrupted"), out


def test_a_python_model_build_stops_within_a_few_dozen_steps_of_the_signal():
    out, err, code = _interrupt(
        "epc.ExplicitNmpc.build(f=cart, x_nominal=[0.0, 0.0], u_nominal=[0.0], Q=[10.0, 1.0], "
        "R=[0.1], N=10, build=ENDLESS, **MPC)", b"ready")
    assert code == 0, err
    word, ready, total = out.split()
    assert word == "interrupted", out
    after = int(total) - int(ready)
    print(f"model calls after the signal: at most {after}")
    # The round's first branch (this thread's) looks for the signal every 32 simulated steps
    # (kClRrtStopPollSteps), the other branch every 32 steps for the stop it sets: under 4 x 32
    # steps of each branch after the signal. A step of this build calls the model about 16
    # times (130,588 calls in 8,160 steps with consecutive_covered = 600: the RK4 simulation
    # and the central-difference Jacobians); a build that went on to its end would call it
    # billions of times more.
    calls_per_step = 16
    assert after < 2 * 4 * 32 * calls_per_step, out
