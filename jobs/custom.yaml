# Explicit droplet centres (in R) read from a CSV file next to this spec (x, y, z[, r]).
# The path is relative to this file's folder and may not leave it.
name: custom
geometry:
  family: custom
  centres_file: data/custom-centres.csv
loading: {lambda_max: 1.5, steps: 5}
mesh: {h: 0.3}
