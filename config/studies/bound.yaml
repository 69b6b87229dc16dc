# The bound study: the bound of each case (python -m susp_ros.bound: the best command sequence IPOPT
# finds with the whole road known, under passive's tire load RMS and strut travel) and every shipped
# law's gap closure G to it. Run it with
#   bash scripts/bound.sh            (= python -m susp_ros.bound study config/studies/bound.yaml --out report/bound --workers 2)
# Each grid is the product of its roads (ISO 8608 classes x seeds) and its set values; the study is the
# grids one after the other: 3 speeds x 3 classes x 2 loads x 2 valves = 36 cases, every law on each.
# No controllers key: every law of susp_ros.control.CONTROLLERS runs on every case.
#
# Case length. An ISO 8608 road fades in over its first 5 m (a raised cosine; the fade length and the
# road's start time are not settable from the params file or the scenario string), so each speed has
# its own grid with road.duration = 5 m / speed + 0.5 s: every case holds 0.5 s of full rough road
# after the fade (0.75-1.0 s, 750-1,000 control periods at 1 kHz). The unilateral tire on every case.
starts: [passive, skyhook, best]
max_iter: 300
grids:
  speed_20:                    # fade 0.25 s + 0.5 s of rough road
    roads: {classes: [B, C, D], seeds: [1]}
    set:
      road.speed: 20.0
      road.duration: 0.75
      vehicle.tire_contact: unilateral
      vehicle.body_mass: [9000.0, 15000.0]   # [kg] empty, loaded
      valve.time_constant: [0.0, 0.02]       # [s] ideal valve, 20 ms valve
  speed_15:                    # fade 0.333 s + 0.5 s
    roads: {classes: [B, C, D], seeds: [1]}
    set:
      road.speed: 15.0
      road.duration: 0.833
      vehicle.tire_contact: unilateral
      vehicle.body_mass: [9000.0, 15000.0]
      valve.time_constant: [0.0, 0.02]
  speed_10:                    # fade 0.5 s + 0.5 s
    roads: {classes: [B, C, D], seeds: [1]}
    set:
      road.speed: 10.0
      road.duration: 1.0
      vehicle.tire_contact: unilateral
      vehicle.body_mass: [9000.0, 15000.0]
      valve.time_constant: [0.0, 0.02]
