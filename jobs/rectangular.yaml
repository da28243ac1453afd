# Square-wave path: m links along ±y, p along +x per half-period; γ = p/m.
name: rectangular
geometry: {family: rectangular, k: 1.7, m: 2, p: 2, periods: 1}
loading: {lambda_max: 2.0, steps: 10}
mesh: {h: 0.3}
