# The tortuosity estimate: G(γ) of the sawtooth pattern (γ = cot θ) with the same network model
# and link law as jobs/network-sample.yaml, for `lmee report sample` to draw beside the random
# samples. n = 16 links so the ends weigh little.
name: network-sawtooth-gamma
description: Sawtooth G against γ = cot θ, network model (reference curve of lmee report sample).
geometry: {family: sawtooth, k: 1.7, n: 16}
solver: {model: network}
loading: {lambda_max: 2.0, steps: 10}
sweep:
  grid:
    theta: [5, 10, 20, 30, 40, 50, 60, 70, 80]
