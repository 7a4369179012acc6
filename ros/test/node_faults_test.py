#!/usr/bin/env python3
"""The nodes' faults over ROS 1 on a real roscore (a master of its own on loopback).

1. Malformed parameters: each node, started with one bad parameter, exits with code 1 and a
   message naming the parameter as the user wrote it (or the scenario key an override names).
2. The test itself is the vehicle (it publishes the odometry at the reference's current start,
   plus an offset; the trajectory and controller nodes run), and checks that
   - 0.5 m below the start the controller takes off (mode takeoff, thrust above hover), and at
     the start of the moving reference it tracks;
   - a NaN estimate gives the safe command (the idle command: hover thrust, no torques) and the
     diagnostics say hold / bad_estimate, and tracking resumes when the estimate is finite again;
   - a stale estimate (the odometry stops) gives hold / stale_estimate, then land after
     hold_for_s with the landing command (land_thrust_scale of the hover thrust).
3. The controller node's database services: save writes the loop's database to ~database_path
   (the count it reports is the diagnostics' database size), load reads it back, and a load from
   a missing file fails naming it.
4. The trajectory node's waypoint service: a call with ~waypoints replaces the reference by the
   minimum-snap spline through them (held at the first waypoint, then moving along the first
   leg); a call with one waypoint is refused, naming the parameter, and the reference is kept.
Every process runs in its own process group and is stopped in `finally`.
"""
import argparse
import math
import os
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros_harness import ros_environment, start, start_roscore, stop  # noqa: E402

HOLD_FOR_S = 1.0
LAND_SCALE = 0.9


def parameter_cases(scenario):
    """(node, extra arguments, rosparam assignments, text the error must contain)."""
    good = ["_scenario:=" + scenario, "_controller:=epc_ros/epc"]
    return [
        ("epc_controller_node", ["_scenario:=" + scenario, "_controller:=epc_ros/epc",
                                 "_seed:=-3"], [], "~seed: expected an integer >= 0"),
        ("epc_controller_node", ["_scenario:=" + scenario], [], "~controller: required"),
        ("epc_controller_node", ["_scenario:=" + scenario, "_controller:=epc_ros/no_such"], [],
         "epc_ros/no_such"),
        ("epc_controller_node", good + ["_stale_after_s:=soon"], [], "~stale_after_s"),
        ("epc_controller_node", good + ["_hold_for_s:=-1"], [], "~hold_for_s"),
        ("epc_controller_node", good + ["_loop:=middle"], [], "loop 'middle'"),
        # A misspelt key in an override: the scenario key, as written, is named.
        ("epc_controller_node", good, [("overrides", "['control.inner.settings.horizn=3']")],
         "horizn"),
        ("epc_controller_node", good, [("overrides", "not-a-list")], "~overrides"),
        ("epc_sim_node", ["_scenario:=" + scenario, "_rate_hz:=-200"], [], "~rate_hz"),
        ("epc_trajectory_node", [], [], "~scenario: required"),
        ("epc_trajectory_node", ["_scenario:=" + scenario, "_spacing_s:=0"], [], "~spacing_s"),
        ("epc_trajectory_node", ["_scenario:=/no/such/file.yaml"], [], "/no/such/file.yaml"),
    ]


def check_parameters(bin_dir, scenario, env, failures):
    for i, (node, args, params, expected) in enumerate(parameter_cases(scenario)):
        name = "bad_%d" % i
        for key, value in params:
            subprocess.run(["rosparam", "set", "/%s/%s" % (name, key), value], env=env,
                           check=True, capture_output=True, timeout=30)
        try:
            r = subprocess.run([os.path.join(bin_dir, node), "__name:=" + name] + args, env=env,
                               capture_output=True, text=True, timeout=60)
        except subprocess.TimeoutExpired:
            failures.append("%s %s did not exit on a bad parameter" % (node, args))
            continue
        out = r.stdout + r.stderr
        if r.returncode != 1 or expected not in out:
            failures.append("%s %s %s: exit %d, expected 1 and '%s' in: %s"
                            % (node, args, params, r.returncode, expected, out.strip()[-400:]))
        else:
            print("ok: %s %s -> %s" % (node, " ".join(a for a in args if "scenario" not in a),
                                       [l for l in out.splitlines() if expected in l][0].strip()))


class Vehicle:
    """The test as the vehicle: publishes odometry at 200 Hz and records what comes back."""

    def __init__(self):
        import rospy
        from nav_msgs.msg import Odometry
        from geometry_msgs.msg import WrenchStamped
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray
        self.rospy = rospy
        self.lock = threading.Lock()
        self.commands, self.diagnostics, self.reference = [], [], None
        self.offset, self.mode = [0.0, 0.0, 0.0], "silent"  # silent | finite | nan
        self.pub = rospy.Publisher("/epc/odometry", Odometry, queue_size=10, tcp_nodelay=True)
        rospy.Subscriber("/epc/command", WrenchStamped, self.on_command, tcp_nodelay=True)
        rospy.Subscriber("/epc/controller_diagnostics", DiagnosticArray, self.on_diagnostics)
        rospy.Subscriber("/epc/reference", Float64MultiArray, self.on_reference)
        self.Odometry = Odometry
        threading.Thread(target=self.run, daemon=True).start()

    def on_command(self, m):
        w = m.wrench
        with self.lock:
            self.commands.append((time.monotonic(), [w.force.z, w.torque.x, w.torque.y,
                                                     w.torque.z]))

    def on_diagnostics(self, m):
        d = m.status[0]
        with self.lock:
            self.diagnostics.append((time.monotonic(), d.level, d.message,
                                     {kv.key: kv.value for kv in d.values}))

    def on_reference(self, m):
        self.reference = list(m.data[2:5])  # the first sample's position

    def run(self):
        rate = self.rospy.Rate(200)
        while not self.rospy.is_shutdown():
            if self.mode != "silent" and self.reference is not None:
                o = self.Odometry()
                o.header.stamp = self.rospy.Time.now()
                o.header.frame_id, o.child_frame_id = "world", "base_link"
                p = o.pose.pose
                p.position.x, p.position.y, p.position.z = [r + d for r, d in
                                                            zip(self.reference, self.offset)]
                if self.mode == "nan":
                    p.position.x = float("nan")
                p.orientation.w = 1.0
                self.pub.publish(o)
            rate.sleep()

    def wait_for(self, predicate, timeout_s, what):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if predicate():
                    return True
            time.sleep(0.02)
        raise RuntimeError("timed out waiting for " + what)

    def last_mode(self):
        return self.diagnostics[-1][3].get("mode") if self.diagnostics else None

    def since(self, t0):
        with self.lock:
            return ([c for t, c in self.commands if t >= t0],
                    [d for d in self.diagnostics if d[0] >= t0])


def check_database_services(v, work, failures):
    import rospy
    from std_srvs.srv import Trigger
    path = os.path.join(work, "controller_database.json")
    if os.path.exists(path):
        os.remove(path)
    rospy.wait_for_service("/epc/controller/save_database", timeout=10.0)
    save = rospy.ServiceProxy("/epc/controller/save_database", Trigger)
    load = rospy.ServiceProxy("/epc/controller/load_database", Trigger)
    rospy.set_param("/epc/controller/database_path", path)
    r = save()
    _, diags = v.since(time.monotonic() - 0.1)
    size = diags[-1][3].get("database_size") if diags else None
    if not (r.success and os.path.exists(path) and r.message.startswith(str(size) + " ")):
        failures.append("save_database: %s '%s' (diagnostics database_size %s)"
                        % (r.success, r.message, size))
    else:
        print("ok: save_database: " + r.message)
    r = load()
    if not r.success:
        failures.append("load_database of the saved file: " + r.message)
    else:
        print("ok: load_database: " + r.message)
    missing = os.path.join(work, "no_such_database.json")
    rospy.set_param("/epc/controller/database_path", missing)
    r = load()
    if r.success or "no_such_database.json" not in r.message:
        failures.append("load_database of a missing file: %s '%s'" % (r.success, r.message))
    else:
        print("ok: load_database refused a missing file: " + r.message)


def check_waypoint_service(v, env, failures):
    import rospy
    from std_srvs.srv import Trigger
    from std_msgs.msg import Float64MultiArray
    windows = []
    rospy.Subscriber("/epc/reference", Float64MultiArray,
                     lambda m: windows.append((time.monotonic(), list(m.data))))
    rospy.wait_for_service("/epc/trajectory/set_waypoints", timeout=10.0)
    call = rospy.ServiceProxy("/epc/trajectory/set_waypoints", Trigger)

    def set_params(points):
        rospy.set_param("/epc/trajectory/waypoints", points)
        rospy.set_param("/epc/trajectory/max_speed_mps", 1.0)
        rospy.set_param("/epc/trajectory/max_acceleration_mps2", 1.0)

    set_params([[0.5]])
    r = call()
    if r.success or "~waypoints" not in r.message:
        failures.append("set_waypoints with one malformed waypoint: %s '%s'" % (r.success,
                                                                             r.message))
    else:
        print("ok: set_waypoints refused [[0.5]]: " + r.message)
    set_params([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0], [2.0, 2.0, 1.5]])
    r = call()
    t_call = time.monotonic()
    if not r.success:
        failures.append("set_waypoints refused three waypoints: " + r.message)
        return
    time.sleep(1.0 + 1.5)  # the start delay (1 s), then 1.5 s along the first leg
    before = [d for t, d in windows if t_call + 0.1 <= t < t_call + 0.9]
    after = [d for t, d in windows if t >= t_call + 2.4]
    held = before and all(abs(d[2]) < 1e-9 and abs(d[3]) < 1e-9 and abs(d[4] - 1.0) < 1e-9
                          for d in before)
    # Along the spline's first leg: x grows from 0 towards 2 (the spline bends towards the next
    # waypoint, so y and z leave the straight line a little).
    moving = after and 0.05 < after[-1][2] < 2.0 and abs(after[-1][3]) < 0.5
    if not (held and moving):
        failures.append("after set_waypoints the windows began at %s, then %s; expected "
                        "[0, 0, 1] held, then x between 0.05 and 2 m"
                        % (before[0][2:5] if before else None, after[-1][2:5] if after else None))
    else:
        print("ok: set_waypoints: %s; the reference held [0, 0, 1], then reached x = %.3f m"
              % (r.message, after[-1][2]))


def check_estimate_faults(bin_dir, scenario, env, work, failures):
    procs = []
    try:
        subprocess.run(["rosparam", "set", "/epc/controller/overrides",
                        "['control.outer.settings.worker.mode=thread', "
                        "'control.inner.settings.worker.mode=thread']"],
                       env=env, check=True, capture_output=True, timeout=30)
        procs.append(start([os.path.join(bin_dir, "epc_trajectory_node"), "__ns:=epc",
                            "__name:=trajectory", "_scenario:=" + scenario],
                           env, os.path.join(work, "trajectory.log")))
        procs.append(start([os.path.join(bin_dir, "epc_controller_node"), "__ns:=epc",
                            "__name:=controller", "_scenario:=" + scenario,
                            "_controller:=epc_ros/epc", "_hold_for_s:=%g" % HOLD_FOR_S,
                            "_land_thrust_scale:=%g" % LAND_SCALE],
                           env, os.path.join(work, "controller.log")))
        os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME",
                                               "ROS_LOG_DIR")})
        import rospy
        rospy.init_node("node_faults_test", disable_signals=True)
        v = Vehicle()
        v.wait_for(lambda: v.reference is not None and len(v.commands) > 20, 60.0,
                   "the reference and the idle commands")
        idle, _ = v.since(0.0)
        safe = idle[-1]
        if not (safe[0] > 0 and safe[1:] == [0.0, 0.0, 0.0]):
            failures.append("the idle command %s is not hover thrust with no torques" % safe)
        # Below the start: takeoff, climbing.
        v.offset = [0.0, 0.0, -0.5]
        v.mode = "finite"
        v.wait_for(lambda: v.last_mode() == "takeoff", 20.0, "takeoff")
        time.sleep(0.3)
        climbing, _ = v.since(time.monotonic() - 0.2)
        if not climbing or not all(c[0] > safe[0] for c in climbing):
            failures.append("takeoff: thrust %s, expected above hover %g"
                            % ([c[0] for c in climbing[:3]], safe[0]))
        else:
            print("ok: 0.5 m below the start -> takeoff, thrust %.3f-%.3f N above hover %.3f N"
                  % (min(c[0] for c in climbing), max(c[0] for c in climbing), safe[0]))
        # At the start of the moving reference: hover, then track at once.
        v.offset = [0.0, 0.0, 0.0]
        v.wait_for(lambda: v.last_mode() == "track", 20.0, "track")
        time.sleep(0.3)
        # NaN estimate.
        t_nan = time.monotonic()
        v.mode = "nan"
        v.wait_for(lambda: v.last_mode() == "hold", 5.0, "hold on a NaN estimate")
        time.sleep(0.2)
        t_hold = time.monotonic()
        time.sleep(0.2)
        commands, diags = v.since(t_hold)
        if not commands or any(c != safe for c in commands):
            failures.append("NaN estimate: commands %s, expected the safe command %s"
                            % (commands[:3], safe))
        statuses = {d[3].get("status") for d in diags}
        if statuses != {"bad_estimate"} or any(d[1] != 1 for d in diags):
            failures.append("NaN estimate: diagnostics statuses %s levels %s, expected "
                            "bad_estimate at WARN" % (statuses, {d[1] for d in diags}))
        print("ok: NaN estimate -> %s (%d commands, all the safe command %s) in %.0f ms"
              % (diags[0][2] if diags else "?", len(commands), safe,
                 1e3 * (t_hold - 0.2 - t_nan)))
        v.mode = "finite"
        v.wait_for(lambda: v.last_mode() == "track", 5.0, "track again")
        # Stale estimate: the odometry stops.
        time.sleep(0.3)
        t_stop = time.monotonic()
        v.mode = "silent"
        v.wait_for(lambda: v.last_mode() == "land", 5.0 + HOLD_FOR_S, "land")
        time.sleep(0.2)
        commands, diags = v.since(t_stop)
        modes = [d[3].get("mode") for d in diags]
        held = [d for d in diags if d[3].get("mode") == "hold"]
        if "hold" not in modes or modes.index("hold") > modes.index("land"):
            failures.append("stale estimate: modes %s, expected hold then land" % modes[:5])
        if not held or any(d[3].get("status") != "stale_estimate" for d in held):
            failures.append("stale estimate: hold statuses %s" % {d[3].get("status") for d in held})
        hold_s = (next(d[0] for d in diags if d[3].get("mode") == "land") - held[0][0]
                  if held else float("nan"))
        if not (HOLD_FOR_S - 0.05 <= hold_s <= HOLD_FOR_S + 0.5):
            failures.append("stale estimate: held %.3f s, expected hold_for_s = %g" % (hold_s,
                                                                                     HOLD_FOR_S))
        land_cmds, landing = v.since(time.monotonic() - 0.15)
        expected_land = [LAND_SCALE * safe[0], 0.0, 0.0, 0.0]
        if not land_cmds or any(abs(c[0] - expected_land[0]) > 1e-9 or c[1:] != [0.0] * 3
                                for c in land_cmds):
            failures.append("land: commands %s, expected %s" % (land_cmds[:2], expected_land))
        print("ok: stale estimate -> hold for %.3f s -> land (%s), landing command %s"
              % (hold_s, landing[-1][2] if landing else "?", expected_land))
        check_database_services(v, work, failures)
        check_waypoint_service(v, env, failures)
        rospy.signal_shutdown("done")
    finally:
        for p in procs:
            stop(p)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--package-path", required=True)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()
    for name in ("package_path", "scenario", "work"):
        setattr(args, name, os.path.abspath(getattr(args, name)))
    os.makedirs(args.work, exist_ok=True)
    t0 = time.monotonic()
    env = ros_environment(args.package_path, args.work)
    bin_dir = os.path.join(args.package_path, "epc_ros", "bin")
    failures = []
    roscore = None
    try:
        roscore = start_roscore(env, args.work)
        check_parameters(bin_dir, args.scenario, env, failures)
        check_estimate_faults(bin_dir, args.scenario, env, args.work, failures)
    finally:
        stop(roscore)
    print("test duration %.1f s" % (time.monotonic() - t0))
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
