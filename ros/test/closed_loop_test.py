#!/usr/bin/env python3
"""Closed loop over ROS 1 topics on a real roscore, checked against `epc run`.

Starts roscore on a free loopback port, launches a vehicle's launch file (--vehicle: the
quadrotor's ch4_ellipse_torque_region.launch or the ground robot's ch5_ground_robot.launch;
simulator, trajectory and controller nodes), records a rosbag, and checks from the bag:
  1. every command is finite;
  2. the position RMSE over the trajectory's first fly_s seconds is close to `epc run`'s for the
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
import shutil
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros_harness import percentile, ros_environment, start, start_roscore, stop  # noqa: E402

# rosbag record's own threshold (it disables recording below it).
ROSBAG_MIN_FREE_BYTES = 2**30


def recorder_complaint(work):
    """rosbag.log's reason when the recorder stopped recording (e.g. the disk filled), or ''."""
    try:
        with open(os.path.join(work, "rosbag.log")) as log:
            for line in log:
                if "Disabling recording" in line:
                    return " (rosbag.log: %s)" % line.strip()
    except OSError:
        pass
    return ""


START_DELAY_S = 1.0  # the trajectory node's wait after the controller subscribes
HOLD_FOR_S = 1.0     # hold before landing on a stale estimate
SEED = 3
# ROS against epc run: the topics add a transport delay (the controller's tick samples an estimate
# up to one 5 ms period old and its command waits up to one period for the simulator's tick), and
# the estimator's noise draws fall on other steps, so the ROS flight is another trial of the same
# seed. The tolerance covers epc run's spread over seeds plus the effect of a 5 ms delay modelled
# in epc run (printed as epc_run_with_5ms_delay_position_rmse_m):
VEHICLES = {
    # Measured (4 s, epc_lwpr): epc run's RMSE over seeds 1-6 spans 0.040-0.051 m (13% about its
    # mean), and the 5 ms delay raises seed 3's from 0.0454 m to 0.0551 m (21%). The tolerance,
    # 25% of epc run's RMSE plus 2 mm, covers one of each.
    "quadrotor": {"launch": "ch4_ellipse_torque_region.launch", "variant": "epc_lwpr",
                  "delay_key": "control.inner.compute_delay", "fly_s": 4.0,
                  "relative_tolerance": 0.25, "absolute_tolerance_m": 0.002},
    # Measured (6 s, robust_epc, seed 3): epc run's RMSE over seeds 1-6 spans 5.36-5.60 mm (2%
    # about its mean); the 5 ms command delay changes seed 3's from 5.37 to 5.31 mm. Over ROS the
    # controller steps on the estimate of the simulator's previous tick, and the estimate loses
    # its cross-covariances (pose, twist and wheels travel in separate blocks,
    # vehicle/skid_steer_messages.hpp), which Robust EPC's tube starts from. Flown through the
    # bridges offline (x-y RMSE): 5.30 mm as epc run, 4.87 with the estimate one tick old, 4.45
    # with the blocks, 4.05 with both, 6.22 with the estimate four ticks (20 ms) old. Three ROS
    # flights measured 4.80, 4.91 and 7.2 mm, the last with a p99 estimate-to-command latency of
    # 19 ms (this machine's load average 8-10), and a fourth 3.22 mm (2.15 mm below epc run's
    # 5.37): the ROS flight is another trial, spread about 2 mm either side. The tolerance, 50% of
    # epc run's RMSE plus 1 mm (3.7 mm), covers that spread with a margin of about 1.5 mm; a
    # busier machine's longer delays can still exceed it.
    # The CTest runs the loop's worker as epc run does (worker.mode=deterministic, its modelled
    # 10 ms latency): with worker.mode=thread, as the launch file runs it, Robust EPC's QPs share
    # this 2-core machine with the other tests and builds, and the same flight measured 8.6 mm
    # (load average 8-10): the database grows more slowly in wall time. EPC is not affected so:
    # 2.69 mm over ROS (thread) against 2.04 mm in epc run and 2.66 offline with the one-tick-old
    # estimate.
    "ground_robot": {"launch": "ch5_ground_robot.launch", "variant": "robust_epc",
                     "delay_key": "control.loop.compute_delay", "fly_s": 6.0,
                     "relative_tolerance": 0.5, "absolute_tolerance_m": 0.001},
}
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


def analyse(bag_path, fly_s):
    import rosbag
    truth, commands, diagnostics, windows = [], [], [], []
    with rosbag.Bag(bag_path) as bag:
        for topic, msg, _ in bag.read_messages(topics=TOPICS):
            if topic == "/epc/ground_truth":
                p = msg.pose.pose.position
                truth.append((msg.header.stamp.to_sec(), [p.x, p.y, p.z]))
            elif topic == "/epc/command":
                w = msg.wrench if hasattr(msg, "wrench") else msg  # WrenchStamped or Twist
                a, b = (w.force, w.torque) if hasattr(w, "force") else (w.linear, w.angular)
                commands.append([a.x, a.y, a.z, b.x, b.y, b.z])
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
        if not (start_clock <= stamp < start_clock + fly_s):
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


def epc_run_rmse(epc, scenario, work, vehicle, extra):
    out = os.path.join(work, "epc_run" + ("_delayed" if extra else ""))
    cmd = [epc, "run", scenario, "--variant", vehicle["variant"], "--seed", str(SEED), "--out",
           out, "--set", "duration_s=%g" % vehicle["fly_s"]] + sum([["--set", e] for e in extra],
                                                                  [])
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, timeout=600)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)["metrics"]["position_rmse_m"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--package-path", required=True)
    ap.add_argument("--epc", required=True)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--vehicle", choices=sorted(VEHICLES), default="quadrotor")
    ap.add_argument("--variant", help="another row of the scenario (default: the vehicle's)")
    ap.add_argument("--controller", help="its controller plug-in (default: the launch file's)")
    ap.add_argument("--set", action="append", default=[],
                    help="an override for every node (key=value), after the launch file's")
    args = ap.parse_args()
    for name in ("package_path", "epc", "scenario", "work"):  # roslaunch runs in ROS_HOME
        setattr(args, name, os.path.abspath(getattr(args, name)))
    vehicle = dict(VEHICLES[args.vehicle])
    if args.variant:
        vehicle["variant"] = args.variant
    fly_s = vehicle["fly_s"]
    os.makedirs(args.work, exist_ok=True)
    # rosbag record stops recording below 1 GiB free, which would read as a controller that never
    # commanded: say so before flying.
    free = shutil.disk_usage(args.work).free
    if free < ROSBAG_MIN_FREE_BYTES:
        print("FAIL: %s has %.0f MiB free; rosbag record needs 1 GiB to record the flight"
              % (args.work, free / 2**20))
        return 1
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
        launch = start(["roslaunch", "--wait", "epc_ros", vehicle["launch"],
                        "scenario:=" + args.scenario, "seed:=%d" % SEED,
                        "variant:=" + vehicle["variant"]]
                       + (["controller:=" + args.controller] if args.controller else []) + [
                        "extra_override:=" + ", ".join(["duration_s=%g" % (fly_s + 10.0)]
                                                       + args.set),
                        "start_delay_s:=%g" % START_DELAY_S, "hold_for_s:=%g" % HOLD_FOR_S],
                       env, os.path.join(args.work, "roslaunch.log"))
        # Wait until the controller tracks, then fly fly_s of trajectory time.
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            if launch.poll() is not None:
                raise RuntimeError("roslaunch exited (%d); see %s/roslaunch.log"
                                   % (launch.returncode, args.work))
            try:
                out = subprocess.run(["rostopic", "echo", "-n", "1",
                                      "/epc/controller_diagnostics/status[0]/message"],
                                     env=env, capture_output=True, text=True, timeout=10).stdout
            except subprocess.TimeoutExpired:
                continue
            if out.startswith("track") or "track:" in out:
                break
        else:
            raise RuntimeError("the controller never reached track")
        time.sleep(START_DELAY_S + fly_s + 0.5)
        # Fault: the estimate stops.
        subprocess.run(["rosnode", "kill", "/epc/sim"], env=env, capture_output=True, timeout=30)
        time.sleep(HOLD_FOR_S + 1.0)
    finally:
        stop(launch)
        stop(recorder)
        stop(roscore)
    result = analyse(bag_path, fly_s)
    failures = []
    if not result["commands"]:
        failures.append("no command recorded" + recorder_complaint(args.work))
    bad = [c for c in result["commands"] if not all(math.isfinite(v) for v in c)]
    if bad:
        failures.append("%d non-finite commands" % len(bad))
    offline = epc_run_rmse(args.epc, args.scenario, args.work, vehicle, [])
    delayed = epc_run_rmse(args.epc, args.scenario, args.work, vehicle, [
        vehicle["delay_key"] + "={model: thesis_tables, times_ms: {ok: 5, intermediate: 5, "
        "fallback: 5}}"])
    ros_rmse = result["rmse"]
    tolerance = vehicle["relative_tolerance"] * offline + vehicle["absolute_tolerance_m"]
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
