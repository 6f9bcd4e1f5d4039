# Robustness maps of docs/campaigns.md: contract v1's paper-a (circle, 20 s, sensors, 10 N·m limit) with
# the plant's mass swept 5-60 kg and the wheel-slip model on a uniform floor of friction coefficient μ.
# The controllers know only the nominal 10 kg robot. Each controller runs its issue-3 tuned gains.
#   afdsc campaign campaigns/robustness-mass-friction.yaml --out out/robustness
name: robustness-mass-friction
contract: v1
simulator: contract-v1
duration: 20.0
batch_size: 120
scenarios: [paper-a]
controllers:
  afdsc: tuned
  dsc: tuned
  smc: tuned
  kanayama: tuned
seeds: 0-9
sweep:
  method: grid
  parameters:
    plant.mass: [5, 10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60]
    plant.mu: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
