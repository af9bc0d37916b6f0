body: vp_pip
frame: 'x distal (long axis), y dorsal, z = x cross y (radial, left hand); origin: hinge point of the PIP palmar plate (middle
  of its hinge line on the MP palmar lip); axes parallel to MP'
units: mm
mesh: vp_pip.stl
landmarks:
  hinge: [0.0, 0.0, 0.0]
  a3_pulley_1: [-1.3281, -2.4553, 0.0]
  a3_pulley_2: [-3.4354, -2.2116, 0.0]
  cr_attach_radial: [-4.7765, 0.9408, 3.4]
  acl_palmar_radial: [-3.1289, 0.4584, 4.4]
  cr_attach_ulnar: [-4.7765, 1.1456, -3.4]
  acl_palmar_ulnar: [-3.1289, 0.4584, -4.4]
  normal_point: [-2.6169, -1.1709, 0.0]
  normal_dir: [0.1736, 0.9848, 0.0]
  joint_axis_center: [-1.5786, 4.7179, 0.0]
measures: {volume_mm3: 93.2809, length_x: 4.9674, triangles: 528}
