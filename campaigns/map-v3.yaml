# The mass x floor-friction map under contract v3 (docs/spec.md, section 6): paper-a's circle, 20 s, seeds 0-9, on
# a uniform floor of friction coefficient mu (v3's tyre: a friction circle per driven wheel, creep band 5 mm/s)
# behind v3's drive (one period of delay, a 2 ms lag), an IMU in the loop, the plant's mass swept 5-60 kg (inertia
# I = 0.56 m / 10). The metrics are taken over [4, 20] s: on a slippery floor the robot may need the first seconds
# to catch a reference it cannot reach at once. The controllers know only the nominal 10 kg robot. AFDSC is the
# core's preset v3 (variant v3; variant default is afdsc.Controller(), preset v2); DSC, SMC and Kanayama run their
# gains tuned under v3 (python/afdsc/control/tuned_gains_v3.json).
#   afdsc campaign campaigns/map-v3.yaml --out out/map-v3
name: map-v3
contract: v3
simulator: contract-v1
duration: 20.0
metric_window_start: 4.0
batch_size: 120
scenarios: [paper-a]
controllers:
  afdsc: v3
  dsc: tuned-v3
  smc: tuned-v3
  kanayama: tuned-v3
seeds: 0-9
sweep:
  method: grid
  parameters:
    plant.mass: [5, 10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60]
    plant.mu: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
