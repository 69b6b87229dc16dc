# Robustness study: the control laws on real roads, loads and a valve that takes time to move,
# and on the paper's two bumps. Run it with
#   python -m susp_ros.sweep --study config/studies/robustness.yaml --out robustness.parquet
# (add --scheduler tcp://HOST:PORT for an existing Dask cluster). Each grid is the product of
# its scenarios (roads: ISO 8608 classes x seeds, as iso8608:<class>:<seed>), the controllers
# and its set values; the study is the grids one after the other: 4860 + 72 = 4932 runs.
# On the roads the tire can leave the road (unilateral: no tension, the wheel flies until it
# lands; lift-offs and lift-off time come out per run); the bumps keep the paper's linear tire.
controllers: [passive, skyhook, groundhook, hybrid, shadd, clipped_lqr, bounded_hybrid, fl_lqr, knee_hybrid, preview_lqr, preview_hybrid, preview_mpc]
grids:
  roads:                       # 9 roads x 5 speeds x 3 masses x 3 valves = 405 cases per controller
    roads:
      classes: [B, C, D]       # ISO 8608 road classes
      seeds: [1, 2, 3]         # random-phase realizations of each class
    set:
      road.duration: 20.0               # [s] per run
      vehicle.tire_contact: unilateral  # no tension in the tire
      road.speed: [5.0, 10.0, 15.0, 20.0, 25.0]            # [m/s]
      vehicle.body_mass: [9000.0, 12000.0, 15000.0]        # [kg] sprung mass, empty to loaded
      valve.time_constant: [0.0, 0.01, 0.02]               # [s] orifice lag, 0 = the paper's ideal valve
  bumps:                       # the paper's two bumps at its speed and mass: 2 x 3 valves per controller
    scenarios: [same_time, different_time]
    set:
      valve.time_constant: [0.0, 0.01, 0.02]
