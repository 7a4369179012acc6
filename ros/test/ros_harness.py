"""What every ROS test here shares: a roscore of its own on a free loopback port, processes in
their own process groups (stopped in `finally`), and the environment the nodes run in."""
import os
import signal
import socket
import subprocess
import time
import xmlrpc.client


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ros_environment(package_path, work):
    """The environment of a test's processes: its own master on loopback, logs under `work`."""
    env = dict(os.environ)
    env.update({"ROS_MASTER_URI": "http://127.0.0.1:%d" % free_port(), "ROS_IP": "127.0.0.1",
                "ROS_HOME": work, "ROS_LOG_DIR": os.path.join(work, "log"),
                "ROS_PACKAGE_PATH": package_path})
    env.pop("ROS_HOSTNAME", None)
    return env


def start(cmd, env, log_path):
    log = open(log_path, "w")
    return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)


def stop(proc, sig=signal.SIGINT, wait_s=10.0):
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, sig)
        proc.wait(timeout=wait_s)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def start_roscore(env, work, timeout_s=30.0):
    """roscore on the port of env's ROS_MASTER_URI, once it answers."""
    uri = env["ROS_MASTER_URI"]
    port = uri.rsplit(":", 1)[1]
    proc = start(["roscore", "-p", port], env, os.path.join(work, "roscore.log"))
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            code, _, _ = xmlrpc.client.ServerProxy(uri).getPid("/test_harness")
            if code == 1:
                return proc
        except OSError:
            pass
        if proc.poll() is not None:
            break
        time.sleep(0.2)
    stop(proc)
    raise RuntimeError("roscore did not answer at %s within %.0f s" % (uri, timeout_s))


def percentile(values, q):
    v = sorted(values)
    if not v:
        return float("nan")
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]
