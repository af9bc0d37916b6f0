# Monte-Carlo: 8 draws of the PIP dorsal proper collateral ligament's K (N) and eps* around
# the params/finger.yaml values, sd ~10 % of each (normal, truncated to positive values).
#   finger-sim sweep examples/montecarlo_sweep.yaml --out out/mc
# The draws are reproducible (seed) and recorded in out/mc/sweep.json and sweep_summary.csv.
base: ../params/finger.yaml
protocol: flexion
montecarlo:
  n: 8
  seed: 1
  draws:
    ligaments.pip.pcl_dorsal.ulnar.k:        {dist: normal, mean: 306,   sd: 30.6,  low: 1.0e-3}
    ligaments.pip.pcl_dorsal.ulnar.eps_star: {dist: normal, mean: 0.360, sd: 0.036, low: 1.0e-3}
    ligaments.pip.pcl_dorsal.radial.k:       {dist: normal, mean: 290,   sd: 29.0,  low: 1.0e-3}
    ligaments.pip.pcl_dorsal.radial.eps_star: {dist: normal, mean: 0.310, sd: 0.031, low: 1.0e-3}
