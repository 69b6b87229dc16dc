# The bound study: the bound of each case (python -m susp_ros.bound: the best command sequence IPOPT
# finds with the whole road known, under passive's dynamic tire load RMS and peak strut travel) and
# every shipped law's gap closure G to it (docs/bound.md, "The bound study"). Run it with
#   bash scripts/bound.sh   (python -m susp_ros.bound study config/studies/bound.yaml --out report/bound --workers 2)
# No controllers key: every law of susp_ros.control.CONTROLLERS runs on every case. Each grid is the
# product of its roads (ISO 8608 classes x seeds) and its set values, the study its grids one after the
# other: 2 loads x 3 speeds x 3 classes x 2 valves = 36 cases, the unilateral tire on every one. The
# grids go load by load, the fastest speed first, so the first 18 cases (--cases 18) hold every class,
# speed and valve at one load.
#
# Case length. An ISO 8608 road fades in over its first 5 m (a raised cosine; neither the fade length
# nor the road's start time can be set from the params file or the scenario string), so each speed
# has its own grid with road.duration = 5 m / speed + 0.5 s: every case holds 0.5 s of full rough road
# after the fade (0.75, 0.833 and 1.0 s: 750-1,000 control periods at 1 kHz).
starts: [passive, skyhook, best]
max_iter: 1500              # IPOPT iterations per start: ISO 8608 cases took 150-600 with the ideal valve
# A case whose valve lags (20 ms): its starts hold each command over 4 control periods (4 ms): with a
# command per period IPOPT took 1,000-1,500 iterations on these cases and stopped at 1,500 on 3 of
# them; held, the same cases converged in 300-530 (docs/bound.md, "A valve that lags: held commands").
# Its starts are passive and the ideal-valve twin's bound sequence (the lagged cases' starts ended
# within 1.4 % of each other when they converged): what keeps the study near two hours on 2 workers.
lagged_hold: 4
lagged_starts: [passive]
grids:
  empty_20:                    # 9 t, 20 m/s: fade 0.25 s + 0.5 s
    roads: {classes: [B, C, D], seeds: [1]}
    set: {vehicle.body_mass: 9000.0, road.speed: 20.0, road.duration: 0.75, vehicle.tire_contact: unilateral,
          valve.time_constant: [0.0, 0.02]}
  empty_15:                    # fade 0.333 s + 0.5 s
    roads: {classes: [B, C, D], seeds: [1]}
    set: {vehicle.body_mass: 9000.0, road.speed: 15.0, road.duration: 0.833, vehicle.tire_contact: unilateral,
          valve.time_constant: [0.0, 0.02]}
  empty_10:                    # fade 0.5 s + 0.5 s
    roads: {classes: [B, C, D], seeds: [1]}
    set: {vehicle.body_mass: 9000.0, road.speed: 10.0, road.duration: 1.0, vehicle.tire_contact: unilateral,
          valve.time_constant: [0.0, 0.02]}
  loaded_20:                   # 15 t
    roads: {classes: [B, C, D], seeds: [1]}
    set: {vehicle.body_mass: 15000.0, road.speed: 20.0, road.duration: 0.75, vehicle.tire_contact: unilateral,
          valve.time_constant: [0.0, 0.02]}
  loaded_15:
    roads: {classes: [B, C, D], seeds: [1]}
    set: {vehicle.body_mass: 15000.0, road.speed: 15.0, road.duration: 0.833, vehicle.tire_contact: unilateral,
          valve.time_constant: [0.0, 0.02]}
  loaded_10:
    roads: {classes: [B, C, D], seeds: [1]}
    set: {vehicle.body_mass: 15000.0, road.speed: 10.0, road.duration: 1.0, vehicle.tire_contact: unilateral,
          valve.time_constant: [0.0, 0.02]}
