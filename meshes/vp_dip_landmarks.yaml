body: vp_dip
frame: 'x distal (long axis), y dorsal, z = x cross y (radial, left hand); origin: hinge point of the DIP palmar plate (middle
  of its hinge line on the DP palmar lip); axes parallel to DP'
units: mm
mesh: vp_dip.stl
landmarks:
  hinge: [0.0, 0.0, 0.0]
  a5_pulley_1: [0.2919, -1.9456, 0.0]
  a5_pulley_2: [-1.6383, -2.1185, 0.0]
  cr_attach_radial: [-4.6581, 0.8634, 2.4]
  acl_palmar_radial: [-2.3021, 0.2819, 3.4]
  cr_attach_ulnar: [-4.6581, 0.8628, -2.4]
  acl_palmar_ulnar: [-2.3021, 0.2819, -3.4]
  normal_point: [-1.9128, -0.8732, 0.0]
  normal_dir: [0.1736, 0.9848, 0.0]
  joint_axis_center: [-1.1518, 3.4424, 0.0]
measures: {volume_mm3: 50.5236, length_x: 4.7989, triangles: 638}
