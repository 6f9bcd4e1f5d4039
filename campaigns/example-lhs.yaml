# A Latin-hypercube robustness check of AFDSC's tuned gains: 64 plant samples × 5 seeds on paper-b50.
#   afdsc campaign campaigns/example-lhs.yaml --out out/lhs
name: afdsc-lhs-plant
simulator: contract-v1
duration: 20.0
batch_size: 100
scenarios: [paper-b50]
controllers:
  afdsc: tuned
seeds: 0-4
sweep:
  method: lhs
  samples: 64
  seed: 1
  parameters:
    plant.mass: {low: 5, high: 60}
    plant.rolling_resistance: {low: 0.005, high: 0.05, log: true}
    plant.disturbance_amplitude: {low: 0.0, high: 2.0}
