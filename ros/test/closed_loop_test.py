#!/usr/bin/env python3
"""Closed loop over ROS 1 topics on a real roscore, checked against `epc run`.

Starts roscore on a free loopback port, launches ch4_ellipse_torque_region.launch (simulator,
trajectory and controller nodes), records a rosbag, and checks from the bag:
  1. every command is finite;
  2. the position RMSE over the trajectory's first FLY_S seconds is close to `epc run`'s for the
     same scenario, seed and duration (tolerance below);
  3. fault: the simulator is stopped (the estimate stops), and the controller goes
     track -> hold -> land and says why in its diagnostics.
Prints the figures and the controller's tick period and estimate-to-command latency (median, p99;
reported, not asserted). Every process runs in its own process group and is killed in `finally`.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros_harness import percentile, ros_environment, start, start_roscore, stop  # noqa: E402

FLY_S = 4.0          # trajectory time flown before the fault
START_DELAY_S = 1.0  # the trajectory node's wait after the controller subscribes
HOLD_FOR_S = 1.0     # hold before landing on a stale estimate
SEED = 3
# ROS against epc run: the topics add a transport delay (the controller's tick samples an estimate
# up to one 5 ms period old and its command waits up to one period for the simulator's tick), and
# the estimator's noise draws fall on other steps, so the ROS flight is another trial of the same
# seed. Measured (4 s, epc_lwpr): epc run's RMSE over seeds 1-6 spans 0.040-0.051 m (13% about
# its mean), and a 5 ms delay modelled in epc run (printed below) raises seed 3's from 0.0454 m
# to 0.0551 m (21%). The tolerance, 25% of epc run's RMSE plus 2 mm, covers one of each.
RELATIVE_TOLERANCE = 0.25
ABSOLUTE_TOLERANCE_M = 0.002
TOPICS = ["/epc/ground_truth", "/epc/command", "/epc/controller_diagnostics", "/epc/reference"]


def reference_at(windows, stamp):
    """The reference position at clock time `stamp` from the latest window sent before it."""
    best = None
    for t_sent, data in windows:
        if t_sent <= stamp:
            best = data
        else:
            break
    if best is None:
        return None, None
    stride = 19
    n = (len(best) - 1) // stride
    tau = best[1] + (stamp - best[0])
    for i in range(n - 1):
        a, b = 1 + i * stride, 1 + (i + 1) * stride
        if best[a] <= tau <= best[b]:
            s = (tau - best[a]) / (best[b] - best[a])
            return tau, [best[a + 1 + j] + s * (best[b + 1 + j] - best[a + 1 + j]) for j in range(3)]
    return tau, None


def analyse(bag_path):
    import rosbag
    truth, commands, diagnostics, windows = [], [], [], []
    with rosbag.Bag(bag_path) as bag:
        for topic, msg, _ in bag.read_messages(topics=TOPICS):
            if topic == "/epc/ground_truth":
                p = msg.pose.pose.position
                truth.append((msg.header.stamp.to_sec(), [p.x, p.y, p.z]))
            elif topic == "/epc/command":
                w = msg.wrench
                commands.append([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y,
                                 w.torque.z])
            elif topic == "/epc/controller_diagnostics":
                d = msg.status[0]
                values = {kv.key: kv.value for kv in d.values}
                diagnostics.append((msg.header.stamp.to_sec(), d.message, values))
            elif topic == "/epc/reference":
                windows.append((msg.data[0], list(msg.data)))
    windows.sort(key=lambda w: w[0])
    # The trajectory's clock start: the first window whose first sample is past t = 0 (before it
    # the node holds the first sample, and the vehicle waits at the start).
    started = [data[0] - data[1] for _, data in windows if data[1] > 0.0]
    start_clock = started[0] if started else float("inf")
    sq, count = 0.0, 0
    for stamp, p in truth:
        if not (start_clock <= stamp < start_clock + FLY_S):
            continue
        _, ref = reference_at(windows, stamp)
        if ref is None:
            continue
        sq += sum((p[i] - ref[i]) ** 2 for i in range(3))
        count += 1
    return {
        "truth": truth, "commands": commands, "diagnostics": diagnostics,
        "rmse": math.sqrt(sq / count) if count else float("nan"), "rmse_samples": count,
    }


def epc_run_rmse(epc, scenario, work, extra):
    out = os.path.join(work, "epc_run" + ("_delayed" if extra else ""))
    cmd = [epc, "run", scenario, "--variant", "epc_lwpr", "--seed", str(SEED), "--out", out,
           "--set", "duration_s=%g" % FLY_S] + sum([["--set", e] for e in extra], [])
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, timeout=600)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)["metrics"]["position_rmse_m"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--package-path", required=True)
    ap.add_argument("--epc", required=True)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    t_start = time.monotonic()
    env = ros_environment(args.package_path, args.work)
    bag_path = os.path.join(args.work, "closed_loop.bag")
    for stale in (bag_path, bag_path + ".active"):
        if os.path.exists(stale):
            os.remove(stale)
    roscore = recorder = launch = None
    try:
        roscore = start_roscore(env, args.work)
        recorder = start(["rosbag", "record", "-O", bag_path] + TOPICS, env,
                         os.path.join(args.work, "rosbag.log"))
        time.sleep(1.0)  # the recorder subscribes before the nodes publish
        launch = start(["roslaunch", "--wait", "epc_ros", "ch4_ellipse_torque_region.launch",
                        "scenario:=" + args.scenario, "seed:=%d" % SEED,
                        "extra_override:=duration_s=%g" % (FLY_S + 10.0),
                        "start_delay_s:=%g" % START_DELAY_S, "hold_for_s:=%g" % HOLD_FOR_S],
                       env, os.path.join(args.work, "roslaunch.log"))
        # Wait until the controller tracks, then fly FLY_S of trajectory time.
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            if launch.poll() is not None:
                raise RuntimeError("roslaunch exited (%d); see %s/roslaunch.log"
                                   % (launch.returncode, args.work))
            out = subprocess.run(["rostopic", "echo", "-n", "1", "/epc/controller_diagnostics/status[0]/message"],
                                 env=env, capture_output=True, text=True, timeout=30).stdout
            if out.startswith("track") or "track:" in out:
                break
        else:
            raise RuntimeError("the controller never reached track")
        time.sleep(START_DELAY_S + FLY_S + 0.5)
        # Fault: the estimate stops.
        subprocess.run(["rosnode", "kill", "/epc/sim"], env=env, capture_output=True, timeout=30)
        time.sleep(HOLD_FOR_S + 1.0)
    finally:
        stop(launch)
        stop(recorder)
        stop(roscore)
    result = analyse(bag_path)
    failures = []
    if not result["commands"]:
        failures.append("no command recorded")
    bad = [c for c in result["commands"] if not all(math.isfinite(v) for v in c)]
    if bad:
        failures.append("%d non-finite commands" % len(bad))
    offline = epc_run_rmse(args.epc, args.scenario, args.work, [])
    delayed = epc_run_rmse(args.epc, args.scenario, args.work, [
        "control.inner.compute_delay={model: thesis_tables, times_ms: {ok: 5, intermediate: 5, "
        "fallback: 5}}"])
    ros_rmse = result["rmse"]
    tolerance = RELATIVE_TOLERANCE * offline + ABSOLUTE_TOLERANCE_M
    if not (abs(ros_rmse - offline) <= tolerance):
        failures.append("ROS position RMSE %.4f m vs epc run %.4f m (tolerance %.4f m)"
                        % (ros_rmse, offline, tolerance))
    modes = [values.get("mode") for _, _, values in result["diagnostics"]]
    tracked = [i for i, m in enumerate(modes) if m == "track"]
    after = modes[tracked[-1] + 1:] if tracked else []
    if "hold" not in after or "land" not in after or after.index("hold") > after.index("land"):
        failures.append("after the estimate stopped the modes were %s, expected hold then land"
                        % sorted(set(after)))
    messages = [msg for _, msg, values in result["diagnostics"] if values.get("mode") == "hold"]
    if not any("stale" in m for m in messages):
        failures.append("the hold was not explained as a stale estimate: %s" % messages[:1])
    tracking = [v for _, _, v in result["diagnostics"] if v.get("mode") == "track"]
    periods = [float(v["period_us"]) for v in tracking if float(v["period_us"]) > 0]
    latency = [float(v["estimate_age_us"]) for v in tracking]
    figures = {
        "ros_position_rmse_m": ros_rmse, "epc_run_position_rmse_m": offline,
        "epc_run_with_5ms_delay_position_rmse_m": delayed, "tolerance_m": tolerance,
        "rmse_samples": result["rmse_samples"], "commands": len(result["commands"]),
        "tick_period_us": {"median": percentile(periods, 0.5), "p99": percentile(periods, 0.99),
                           "max": max(periods) if periods else float("nan")},
        "estimate_to_command_us": {"median": percentile(latency, 0.5),
                                   "p99": percentile(latency, 0.99)},
        "test_duration_s": time.monotonic() - t_start,
    }
    print(json.dumps(figures, indent=2))
    with open(os.path.join(args.work, "figures.json"), "w") as f:
        json.dump(figures, f, indent=2)
    for msg in failures:
        print("FAIL: " + msg)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
