# Validation of the error estimators (docs/accuracy.md, bench/accuracy_validation.py): a small
# sawtooth (k = 1.7, θ = 40°, n = 1, rounded necks ρ = 0.15 R, elastomer margin 1 R) on three
# nested levels of one base mesh (h = 0.6 R, h_far = 2 R; h = 0.6, 0.3, 0.15 R). The finest level
# is 4× finer than level 0, whose estimated error (from levels 0 and 1) is checked against it.
# Memory: the finest level held 18.4 GB resident on one rank (Debian 12, 2026-12-24) and was
# killed by the OOM killer beside other jobs on a 24 GB machine: run it alone, or on 2+ ranks.
name: validation-sawtooth
geometry: {family: sawtooth, k: 1.7, theta: 40.0, n: 1, margin: 1.0}
loading: {lambda_max: 1.2, steps: 2}
mesh: {h: 0.6, h_far: 2.0, neck_fillet: 0.15}
solver: {mechanics: direct}
convergence: {levels: 3, nested: true}
