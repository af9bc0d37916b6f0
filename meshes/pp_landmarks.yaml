body: pp
frame: 'x distal (long axis), y dorsal, z = x cross y (radial, left hand); origin: centre of the PP base (deepest point of
  the MCP glenoid)'
units: mm
mesh: pp.stl
landmarks:
  origin: [0.0, 0.0, 0.0]
  pip_axis_center: [39.1, -0.3, 0.0]
  pip_axis_dir: [0.0, 0.0, 1.0]
  pip_condyle_center_radial: [39.1, -0.3, 2.45]
  pip_condyle_center_ulnar: [39.1, -0.3, -2.45]
  lateral_concavity_radial: [38.7, 0.3, 4.7]
  pcl_origin_dorsal_radial: [38.5257, 2.2924, 5.015]
  pcl_origin_central_radial: [36.9679, 1.3, 5.0049]
  pcl_origin_palmar_radial: [36.8874, -0.5452, 5.2]
  acl_origin_radial: [37.55, -1.6919, 5.2]
  lateral_concavity_ulnar: [38.7, 0.3, -4.7]
  pcl_origin_dorsal_ulnar: [38.5257, 2.2924, -4.8965]
  pcl_origin_central_ulnar: [36.9679, 1.3, -4.8864]
  pcl_origin_palmar_ulnar: [36.8874, -0.5452, -5.2]
  acl_origin_ulnar: [37.55, -1.6919, -5.2]
  cr_pip_radial: [28.1, -1.5369, 3.7798]
  cr_pip_ulnar: [28.1, -1.5369, -3.7799]
  head_dorsal: [39.1, 3.5894, 2.45]
  head_palmar: [39.1, -4.1894, 2.45]
  a2_pulley: [28.1, -5.4369, 0.0]
  fdp_slider: [10.0, -5.4369, 0.0]
  orl_radial: [28.0948, -1.7528, 4.7016]
  orl_ulnar: [28.0948, -1.7525, -4.7018]
  head_tip: [43.0, -0.3, 2.45]
measures: {pip_head_thickness: 7.7788, pip_joint_thickness_external: 15.8, volume_mm3: 2847.0133, length_x: 44.7053, triangles: 10264}
