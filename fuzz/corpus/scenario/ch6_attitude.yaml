name: ch6_attitude
description: "Ch. 6.2.2: explicit adaptive NMPC attitude database (N=15, roll/pitch and torque constraints), 600 s of random trajectories with LQR translational control; database simplification"
waiting_for: "the explicit adaptive NMPC database builder and query"
thesis:
  chapter: 6
  tables: ["6.3", "6.4"]
  database_size: 570
seed: 1
plant: {type: quadrotor, vehicle: thesis_790g}
trajectory: {type: random, duration_s: 600}
control:
  outer: {controller: lqr, rate_hz: 100}
  inner: {controller: explicit_nmpc, rate_hz: 200, settings: {horizon: 15}}
