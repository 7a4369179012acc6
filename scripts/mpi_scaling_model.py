#!/usr/bin/env python3
"""Strong-scaling model of `epc explicit-build` on MPI ranks (README, "On MPI").

From a round log (`epc explicit-build --round-log FILE`, any rank count) it takes the measured
distribution of branch lengths (steps), the bytes per branch and the merge time per branch, and
predicts the wall time of a build on K ranks with rounds of R branches:

  T(K, R) = (B / R) * [ t_step * E[max_k sum of rank k's steps] * max(1, K / cores)
                        + m * R + alpha * ceil(log2 K) + beta * R * b * (K - 1) / K ]

B branches in all (measured: the same for R = 2 and 8), t_step the CPU time of one simulated
step, m the merge (and next-target) time per branch, replicated on every rank, b the bytes of
a branch's result, alpha and beta the all-gather's latency and inverse bandwidth. E[max ...] is
estimated by resampling the logged branch lengths, dealt to ranks as the executor deals them
(branch j to rank j mod K).

usage: mpi_scaling_model.py ROUND_LOG --step-us T [--cores C] [--alpha-us A] [--gbps G]
                            [--ranks 1,2,4,64,512] [--rounds R|K|8K ...]
"""
import argparse
import csv
import math
import random


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("log")
    ap.add_argument("--step-us", type=float, required=True, help="CPU time per simulated step")
    ap.add_argument("--cores", type=int, default=10**6, help="cores available to the ranks")
    ap.add_argument("--alpha-us", type=float, default=2.0, help="all-gather latency per stage")
    ap.add_argument("--gbps", type=float, default=10.0, help="all-gather bandwidth, GB/s")
    ap.add_argument("--ranks", default="1,2,4,64,512")
    ap.add_argument("--round-sizes", default="2,K,8K")
    ap.add_argument("--samples", type=int, default=2000)
    a = ap.parse_args()
    rows = list(csv.DictReader(open(a.log)))
    steps = [int(s) for r in rows for s in r["branch_steps"].split()]
    branches = len(steps)
    bytes_per_branch = sum(int(r["bytes"]) for r in rows) / branches
    merge_per_branch = sum(float(r["merge_s"]) for r in rows) / branches
    t_step = a.step_us * 1e-6
    rng = random.Random(1)
    serial = sum(steps) * t_step + branches * merge_per_branch
    print(f"log: {branches} branches, {sum(steps)} steps (mean {sum(steps) / branches:.0f}, "
          f"max {max(steps)}), {bytes_per_branch:.0f} bytes and {merge_per_branch * 1e6:.1f} us "
          f"of merge per branch; one rank, one branch at a time: {serial:.2f} s")
    print("| K | round size R | simulate s | merge s | all-gather s | total s | speedup | "
          "efficiency |")
    print("|---|---|---|---|---|---|---|---|")
    for k in [int(x) for x in a.ranks.split(",")]:
        for spec in a.round_sizes.split(","):
            r = int(spec[:-1] or 1) * k if spec.endswith("K") else int(spec)
            if r < 1:
                continue
            rounds = branches / r
            expected_max = 0.0
            for _ in range(a.samples):
                draw = [rng.choice(steps) for _ in range(r)]
                share = [sum(draw[j] for j in range(q, r, k)) for q in range(min(k, r))]
                expected_max += max(share)
            expected_max /= a.samples
            simulate = rounds * t_step * expected_max * max(1.0, k / a.cores)
            merge = rounds * merge_per_branch * r
            gather = 0.0
            if k > 1:
                gather = rounds * (a.alpha_us * 1e-6 * math.ceil(math.log2(k)) +
                                   r * bytes_per_branch * (k - 1) / k / (a.gbps * 1e9))
            total = simulate + merge + gather
            print(f"| {k} | {r} | {simulate:.2f} | {merge:.2f} | {gather:.3f} | {total:.2f} | "
                  f"{serial / total:.2f} | {serial / total / k:.0%} |")


if __name__ == "__main__":
    main()
