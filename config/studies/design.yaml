# Design subset of the robustness study: the cases python -m susp_ros.tune --objective robust scores a
# candidate law on (the controller named here is replaced by the candidate; passive is the baseline).
# The law is then validated on the whole of config/studies/robustness.yaml: its seeds 2 and 3, the 12 t
# body, the speeds 10 and 20 m/s and the 10 ms valve are never seen by the design.
controllers: [passive]
grids:
  roads:                       # 3 classes x 3 speeds x 2 masses x 2 valves = 36 road cases
    roads:
      classes: [B, C, D]
      seeds: [1]
    set:
      road.duration: 20.0
      road.speed: [5.0, 15.0, 25.0]
      vehicle.body_mass: [9000.0, 15000.0]
      valve.time_constant: [0.0, 0.02]
      vehicle.tire_contact: unilateral
  bumps:                       # the 16 targets of the paper's Tables 2 and 3, ideal valve
    scenarios: [same_time, different_time]
