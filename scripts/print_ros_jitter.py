#!/usr/bin/env python3
"""Prints the ROS loop's jitter table from the closed-loop flights' figures.json files.

Usage: print_ros_jitter.py FIGURES.json ... (written by ros/test/closed_loop_test.py; `make
ros-jitter` runs the flights and this).
"""
import json
import sys


def main():
    if len(sys.argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    print(f"{'flight':<14} {'measure':<22} {'median ms':>10} {'p99 ms':>10}")
    for path in sys.argv[1:]:
        with open(path) as f:
            figures = json.load(f)
        name = "ground robot" if "ground_robot" in path else "quadrotor"
        for key, label in (("tick_period_us", "tick period"),
                           ("estimate_to_command_us", "estimate to command")):
            v = figures.get(key)
            if v is None:
                print(f"{path}: no '{key}'", file=sys.stderr)
                return 1
            print(f"{name:<14} {label:<22} {v['median'] / 1e3:>10.2f} {v['p99'] / 1e3:>10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
