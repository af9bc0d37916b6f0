body: dp
frame: 'x distal (long axis), y dorsal, z = x cross y (radial, left hand); origin: DIP flexion axis centre (midpoint of the
  MP head condyle centres)'
units: mm
mesh: dp.stl
landmarks:
  origin: [0.0, 0.0, 0.0]
  pcl_insertion_dorsal_radial: [3.4, 1.6, 4.2492]
  pcl_insertion_central_radial: [3.3, 0.0, 5.2784]
  pcl_insertion_palmar_radial: [2.8, -1.8, 4.4814]
  acl_insertion_radial: [2.6, -2.8991, 4.5065]
  pcl_insertion_dorsal_ulnar: [3.4, 1.6, -4.2492]
  pcl_insertion_central_ulnar: [3.3, 0.0, -5.2784]
  pcl_insertion_palmar_ulnar: [2.8, -1.8, -4.4816]
  acl_insertion_ulnar: [2.6, -2.8991, -4.5065]
  vp_dip_hinge: [1.1518, -3.4424, 0.0]
  fdp_insertion: [4.6, -3.6895, 0.0]
  terminal_tendon_radial: [1.0, 3.3948, 2.0]
  terminal_tendon_ulnar: [1.0, 3.3084, -2.0]
  tuft_tip: [21.0, 0.0, 0.0]
measures: {volume_mm3: 461.5681, length_x: 20.1253, triangles: 7952}
