frame: PP body frame at the extended pose (x distal, y dorsal, z radial for the left hand)
units: mm
quaternion: wxyz, body frame -> PP frame
bodies:
  pp:
    mesh: pp.stl
    landmarks: pp_landmarks.yaml
    position: [0.0, 0.0, 0.0]
    quaternion: [1.0, 0.0, 0.0, 0.0]
  mp:
    mesh: mp.stl
    landmarks: mp_landmarks.yaml
    position: [39.1, -0.3, 0.0]
    quaternion: [1.0, 0.0, 0.0, 0.0]
  dp:
    mesh: dp.stl
    landmarks: dp_landmarks.yaml
    position: [65.7, -0.5, 0.0]
    quaternion: [1.0, 0.0, 0.0, 0.0]
  vp_pip:
    mesh: vp_pip.stl
    landmarks: vp_pip_landmarks.yaml
    position: [40.6786, -5.0179, 0.0]
    quaternion: [1.0, 0.0, 0.0, 0.0]
  vp_dip:
    mesh: vp_dip.stl
    landmarks: vp_dip_landmarks.yaml
    position: [66.8518, -3.9424, 0.0]
    quaternion: [1.0, 0.0, 0.0, 0.0]
hinges:
  vp_pip:
    parent: mp
    point_in_parent: vp_pip_hinge
    axis: [0.0, 0.0, 1.0]
  vp_dip:
    parent: dp
    point_in_parent: vp_dip_hinge
    axis: [0.0, 0.0, 1.0]
