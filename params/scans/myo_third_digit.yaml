# Scan description: the MyoHand third-digit bone set (MyoHub/myo_sim, Apache-2.0; geometry
# from the OpenSim MoBL model). The STL files are NOT part of finger_sim: give the folder
# that holds them (e.g. /work/shared/real_meshes/myo_third_digit) to
# finger_sim.geometry.scan.load_scan_set(this_file, folder).
#
# Source convention: RIGHT hand, metres, each bone in its own frame, long axis -y
# (distal), x lateral (= radial), z dorsal (the flat, wide palmar face of the shafts is on
# -z; the PP shaft is convex towards +z). The frames differ by pure translations; the
# source model's PIP/DIP hinge axes are +x through the MP/DP frame origins.
#
# Decision: MIRROR to the finger_sim LEFT-hand convention, so that the scan can be used
# with every left-hand parameter and landmark name unchanged:
#     x_ours = -y_src (distal),  y_ours = z_src (dorsal),  z_ours = +x_src (radial).
# This is a reflection (det = -1); load_bone_mesh re-winds the faces so the normals stay
# outward. (A proper rotation would instead give z_ours = -x_src = ulnar for this right
# hand, i.e. radial/ulnar names swapped.)
# transform: 4x4 applied AFTER scaling to mm (units: m -> mm). Origins follow
# finger_sim: PP = deepest point of the base glenoid (measured by a ray along the long
# axis through the base-section centroid); MP = the source PIP hinge origin; DP = the
# source DIP hinge origin. pose: body origin in the PP frame at the source's (extended)
# pose, identity rotation. The source long axes are not exactly along x (PP shaft tilts
# about 3 deg dorsally); x is kept as the source axis so the hinge axes stay exactly z.
# With these poses the bones do not intersect; the smallest gaps are 0.60 mm at both the
# PIP and the DIP (measured).
#
# landmarks (mm, body frame, ours) measured on the meshes: condyle centres by
# least-squares circle fits of sagittal sections at 45 % of the head half-width either
# side of the head centre; head_dorsal/palmar by rays at the axis through the radial
# condyle; lateral_concavity_* = most lateral head point at the axis level (the MoBL
# heads have no distinct concavity); tubercles / lip / FDP insertion = extreme vertices
# of the base region. measures: condyle radii, head width/thickness, volume, extents.
units: m
hand_source: right
hand_frame: left   # after the mirror in `transform`
bones:
  pp:
    file: 3proxph.stl
    units: m
    transform:
    - [0.0, -1.0, 0.0, -6.63]
    - [0.0, 0.0, 1.0, -1.988]
    - [1.0, 0.0, 0.0, -1.141]
    - [0.0, 0.0, 0.0, 1.0]
    pose:
      position: [0.0, 0.0, 0.0]
      quaternion: [1.0, 0.0, 0.0, 0.0]
    landmarks:
      origin: [0.0, 0.0, 0.0]
      pip_axis_center: [37.581, 4.242, 0.509]
      pip_axis_dir: [0.0, 0.0, 1.0]
      pip_condyle_center_radial: [37.917, 4.328, 2.549]
      pip_condyle_center_ulnar: [38.102, 4.264, -1.912]
      head_dorsal: [37.581, 7.133, 2.549]
      head_palmar: [37.581, 1.476, 2.549]
      lateral_concavity_radial: [37.581, 4.242, 4.415]
      lateral_concavity_ulnar: [37.581, 4.242, -3.845]
      head_tip: [40.978, 4.407, 3.058]
    measures: {condyle_radius_radial: 2.802, condyle_radius_ulnar: 2.774, head_width: 9.914, head_thickness: 5.658, volume_mm3: 2108.195,
      length_x: 42.42, width_z: 13.626, depth_y: 12.022}
  mp:
    file: 3midph.stl
    units: m
    transform:
    - [0.0, -1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 1.0]
    pose:
      position: [37.581, 4.242, 0.509]
      quaternion: [1.0, 0.0, 0.0, 0.0]
    landmarks:
      origin: [0.0, 0.0, 0.0]
      dip_axis_center: [29.047, 1.954, 1.365]
      dip_axis_dir: [0.0, 0.0, 1.0]
      dip_condyle_center_radial: [28.977, 2.127, 3.11]
      dip_condyle_center_ulnar: [29.111, 1.872, -0.179]
      head_dorsal: [29.047, 3.826, 3.11]
      head_palmar: [29.047, 0.27, 3.11]
      lateral_concavity_radial: [29.047, 1.954, 4.875]
      lateral_concavity_ulnar: [29.047, 1.954, -1.974]
      dorsal_tubercle: [5.366, 4.774, 0.24]
      palmar_lip: [4.897, -2.697, 0.029]
      head_tip: [31.216, 2.015, -1.03]
    measures: {condyle_radius_radial: 1.701, condyle_radius_ulnar: 1.785, head_width: 7.308, head_thickness: 3.556, volume_mm3: 813.137,
      length_x: 28.456, width_z: 10.342, depth_y: 7.471}
  dp:
    file: 3distph.stl
    units: m
    transform:
    - [0.0, -1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 1.0]
    pose:
      position: [66.628, 6.196, 1.874]
      quaternion: [1.0, 0.0, 0.0, 0.0]
    landmarks:
      origin: [0.0, 0.0, 0.0]
      tuft_tip: [18.544, 1.369, 1.121]
      fdp_insertion: [4.498, -2.686, 1.822]
      dorsal_tubercle: [3.164, 2.365, -0.138]
    measures: {volume_mm3: 245.739, length_x: 16.826, width_z: 8.54, depth_y: 5.051}

