# P8: the ORL stiffness sweep, K/K0 in {0, 0.25, 0.5, 1, 2, 4} on both sides (scale
# multiplies the ORL's K of params/finger.yaml; 0 = no ORL force), each a full flexion.
#   finger-sim sweep examples/orl_sweep.yaml --out out/orl_sweep
# One folder per variant: out/orl_sweep/orl_scale_0, orl_scale_0.25, ... orl_scale_4.
base: ../params/finger.yaml
protocol: flexion
grid:
  "orl.ulnar.scale,orl.radial.scale": [0, 0.25, 0.5, 1, 2, 4]    # comma: both sides set together
