# Lesions: the intact finger and three cuts, each a full flexion.
#   finger-sim sweep examples/lesion_sweep.yaml --out out/lesions
base: ../params/finger.yaml
protocol: flexion
variants:
  intact: {}
  cut_pip_pcl_dorsal:                  # PIP dorsal proper collateral ligament, both sides
    set: [ligaments.pip.pcl_dorsal.ulnar.enabled=false, ligaments.pip.pcl_dorsal.radial.enabled=false]
  cut_check_reins:                     # PIP and DIP check-rein ligaments, both sides
    set: [ligaments.pip.check_rein.ulnar.enabled=false, ligaments.pip.check_rein.radial.enabled=false,
          ligaments.dip.check_rein.ulnar.enabled=false, ligaments.dip.check_rein.radial.enabled=false]
  cut_orl:                             # oblique retinacular ligament, both sides
    set: [orl.ulnar.enabled=false, orl.radial.enabled=false]
