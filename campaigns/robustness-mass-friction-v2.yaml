# The mass x floor-friction map under contract v2 (docs/contract-v2.md): paper-a's circle, 20 s, seeds 0-9, on
# a uniform floor of friction coefficient mu (v2's floor, with mu swept) behind v2's drive (one period of
# delay, a 2 ms lag), the plant's mass swept 5-60 kg (inertia I = 0.56 m / 10). The controllers know only the
# nominal 10 kg robot. AFDSC is what afdsc.Controller() ships; the baselines run their v2-tuned gains (0.3 N m
# chattering bound, the same budget; python/afdsc/control/tuned_gains_v2.json).
#   afdsc campaign campaigns/robustness-mass-friction-v2.yaml --out out/robustness-v2
name: robustness-mass-friction-v2
contract: v2
simulator: contract-v1
duration: 20.0
batch_size: 120
scenarios: [paper-a]
controllers:
  afdsc: default
  dsc: tuned-v2
  smc: tuned-v2
  kanayama: tuned-v2
seeds: 0-9
sweep:
  method: grid
  parameters:
    plant.mass: [5, 10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60]
    plant.mu: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
