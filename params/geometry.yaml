# finger_sim parametric bone geometry: LEFT third (middle) digit, PP / MP / DP and the
# PIP / DIP palmar plates. Read by finger_sim.geometry.parametric.make_geometry.
#
# Units: mm, degrees. Every body is described in its own body frame (see the
# docstring of finger_sim/geometry/parametric.py):
#   x = long axis pointing distal, y = dorsal, z = x cross y (radial for a left hand).
#   PP origin = centre of its base (deepest point of the proximal glenoid);
#   MP origin = PIP flexion axis centre; DP origin = DIP flexion axis centre;
#   palmar plate origin = its hinge point.
#
# Sources (keys used in the comments below):
#   [BRIEF]  the geometry task brief / MODEL.md sec. 7 (target lengths, joint thickness).
#   [MYO]    own measurements of the MyoHand third-digit bones
#            (/work/shared/real_meshes/myo_third_digit, MoBL/OpenSim origin, right hand):
#            PP 42.4 x 13.6 x 12.0 mm (length x width x depth), base 13.3 wide,
#            mid-shaft 9.0 wide x 5.7 deep, head 9.9 wide, condyle sagittal radius 2.7;
#            MP 28.5 long, base 10.3 wide, head condyle radius 1.75; DP 16.8 long,
#            base 8.5 wide. The MoBL bones are a small, smoothed template, so they are
#            used for proportions and shapes; absolute sizes follow [BRIEF] and [ASH].
#   [ASH]    Ash HE, Unsworth A. Proximal interphalangeal joint dimensions for the design
#            of a surface replacement prosthesis. Proc IMechE H 210 (1996) 95-108:
#            PP head of the middle finger about 10-11 mm wide, bicondylar, condyle
#            sagittal radii about 3.5-4.5 mm with small radial/ulnar differences,
#            shallow intercondylar groove. Values here are rounded, not copied.
#   [ALLISON] Allison DM. Anatomy of the collateral ligaments of the proximal
#            interphalangeal joint. J Hand Surg 30A (2005) 1026-1031: crescent-shaped
#            PCL origin around the lateral concavity, insertion on the lateral base.
#   [BOWERS] Bowers WH et al. The proximal interphalangeal joint volar plate I.
#            J Hand Surg 5 (1980) 79-88: thick distal plate attached to the MP base
#            palmar lip, check-rein ligaments proximally on the PP diaphysis at the
#            A2 margin next to the joint.
#   [DOYLE]  Doyle JR. Anatomy of the finger flexor tendon sheath and pulley system.
#            J Hand Surg 13A (1988) 473-484: A2 on the proximal two thirds of the PP,
#            A3 on the PIP volar plate, A4 at mid MP, A5 on the DIP volar plate.
#   [AN]     An KN et al. Tendon excursion and moment arm of index finger muscles.
#            J Biomech 16 (1983) 419-425: FDP moment arm about 7-8 mm at the PIP and
#            about 5 mm at the DIP in extension -> tendon control points offsets.
#   [CHOICE] modelling choice, documented in place.

units: mm
hand: left
digit: 3

# Segments per full circle (condyles, shaft cross-sections, tubercle spheres). Sets the
# triangle count: PP/MP/DP about 9.7k/9.1k/8.0k triangles at 48, 2.8-3.5k at 24,
# 12.8-15.7k at 64, 26-32k at 96 (plates 0.3-2k). Chosen by the convergence study
# benchmarks/resolution.py: at the compressed seat (tests/test_seat.py, clearance +
# 0.05 mm) the overlap volume and net force of the PIP and DIP pairs change by at most
# 1.4 % from 48 to 96 (3.2x the triangles) and 1.3 % to 128; 32 gives 2.2 %. [CHOICE]
resolution: 48

# Joint thickness of the reference model (MODEL.md sec. 7). This is the external
# (skin-to-skin) dorsopalmar thickness used by the Armstrong & Chaffin regression; the
# bony head thickness (about 7.8 / 5.6 mm here) is written to the landmark files. [BRIEF]
joint_thickness: {pip: 15.8, dip: 11.3}

# Radial clearance between a head and the matching concave surfaces (MP/DP base facets,
# palmar plate inner face) at the assembled extended pose: the proximal head is dilated
# by this much and subtracted. "Not a perfect fit", small compared with the 0.1 mm
# penetration the contact allows. [BRIEF][CHOICE]
clearance: {pip: 0.15, dip: 0.12}

# Extra clearance at the crest of the median ridge of the MP / DP base (the ridge that
# fills the intercondylar groove). With the facets an exact offset of the condyles, the
# crest sits only about 0.07 (PIP) / 0.03 mm (DIP) farther from the groove bottom than the
# facets from the condyles, so a compressive load of a few hundredths of a mm bridges the
# two condyle contacts across the groove into one overlap piece whose centroid lies in
# the groove (MODEL.md sec. 2: one force per condyle). The carving tool gets a thin barrel
# about the flexion axis at the notch bottom, reaching `depth` beyond the dilated notch
# with a round coronal profile (`coronal_radius`): the crest becomes a shallow rounded
# channel about 0.3 mm wide, the flanks of the ridge (which resist sideways sliding) and
# the facets keep the clearance above. Checked by tests/test_seat.py. [CHOICE]
groove_relief:
  pip: {depth: 0.15, coronal_radius: 0.5}
  dip: {depth: 0.12, coronal_radius: 0.4}
# Longest mesh edge (mm) of the MP / DP base allowed to cross the notch plane: longer
# ones (e.g. on the planar lip-end face, from one facet to the other) are bisected. The
# contact kernel joins overlap regions through edges whose two ends are both inside the
# other bone, so one long edge between the facets would merge the two condyle pieces.
# [CHOICE]
groove_edge_max: 0.25

# Cross-section stations of each shaft loft: [x, y_centre, width, dorsal_half_height,
# palmar_half_height, palmar_exponent]. Sections are superellipses: elliptic dorsally,
# flatter palmarly (exponent > 2 gives the flat palmar face of the phalanges).
# Interpolated monotonically (PCHIP) between stations.

pp:
  base_x: -2.0          # x of the proximal rim of the base (glenoid rim) [CHOICE]
  length: 45.0          # rim to head tip [BRIEF] (MYO 42.4)
  glenoid_radius: 9.0   # sphere carving the MCP glenoid, about the MC head radius [CHOICE]
  glenoid_depth: 1.5    # glenoid cavity depth; the PP origin is its deepest point [CHOICE]
  base_round: 1.0       # rounding length of the base rim [CHOICE]
  stations:             # width 15 at the base, 9.2 x 6.4 mid shaft [MYO][ASH]
    - [-2.0, 0.0, 14.6, 4.8, 5.8, 2.5]
    - [ 2.0, 0.0, 15.0, 5.0, 6.0, 2.6]
    - [ 7.0, 0.5, 12.0, 4.0, 4.3, 3.0]
    - [14.0, 0.9, 10.2, 3.5, 3.3, 3.5]
    - [22.0, 1.0,  9.4, 3.3, 3.1, 3.5]
    - [30.0, 0.8,  9.0, 3.2, 3.0, 3.5]
    - [36.0, 0.3,  9.0, 3.2, 3.0, 3.2]
  neck_x_from_axis: -3.0       # neck section joined (convex hull) to each condyle [CHOICE]
  neck: [9.0, 3.3, 3.1, 3.0]   # width, dorsal/palmar half height, exponent [MYO]
  base_tubercles:              # [x, y, |z|, radius]: MCP collateral insertions, palmar tubercles [CHOICE]
    lateral: [3.0, 0.3, 6.9, 2.2, 2.0, 0.9]          # ellipsoids [x, y, |z|, ax, ay, az]
    palmar_lateral: [3.0, -5.4, 5.0, 2.0, 1.0, 1.4]
  head:                         # PIP head (proximal member of the PIP joint)
    axis_y: -0.3                # y of the PIP axis centre (head slightly palmar) [MYO]
    condyle_radius_radial: 3.9  # sagittal radius; head tip = axis + this [ASH] (MYO 2.7)
    condyle_radius_ulnar: 3.75  # slight asymmetry (radial condyle larger by 0.15) [ASH][CHOICE]
    condyle_offset_x_ulnar: 0.0    # both condyle centres on one flexion axis (exact rotation symmetry) [CHOICE]
    coronal_radius: 3.3         # condyle convexity in the coronal plane [CHOICE]
    condyle_z: 2.45             # |z| of each condyle centre; groove depth = Rc - sqrt(Rc^2 - zc^2) = 1.1 mm [ASH]
    half_width: 5.2             # lateral faces at |z| = 5.2 -> head width 10.4 [ASH] (MYO 9.9)
    concavity_radius: 3.0       # sphere radius carving the lateral concavity [ALLISON][CHOICE]
    concavity_depth: 0.5        # depth of the lateral concavity (CL origin) [ALLISON][CHOICE]
    concavity_offset: [-0.4, 0.6]  # concavity centre from the axis (x, y): dorsal-proximal [ALLISON]
    ligament_arc_radius: 2.0    # PCL origin crescent radius around the concavity centre [ALLISON]

mp:
  length: 28.0              # lip to head tip, target [BRIEF] (MYO 28.5); checked in tests
  base_start_x: 1.8         # proximal end of the base block before carving the facets [CHOICE]
  base_round: 1.5
  stations:                 # base 12.4 x 8.8, mid shaft 7.7 x 4.7 [MYO][CHOICE]
    - [ 1.8, 0.0, 12.4, 4.3, 4.4, 2.5]
    - [ 3.5, 0.0, 12.4, 4.4, 4.4, 2.6]
    - [ 7.0, 0.2,  9.6, 3.0, 2.9, 3.0]
    - [13.0, 0.3,  8.0, 2.5, 2.3, 3.5]
    - [19.0, 0.3,  7.6, 2.4, 2.2, 3.5]
  neck_x_from_axis: -2.2
  neck: [7.4, 2.5, 2.4, 3.0]
  # PIP base features (distal member of the PIP joint)
  lip_end_angle: -70.0      # palmar lip ends at this angle about the PIP axis (0 = distal, +90 dorsal) [BOWERS][CHOICE]
  palmar_lip:               # two hull spheres per side [x, y, |z|, r] before carving [CHOICE]
    - [1.0, -4.3, 3.2, 1.1]
    - [3.2, -4.4, 3.8, 1.2]
  # tubercles: ellipsoids [x, y, |z|, semi-axis x, y, z], protruding 0.4-0.7 mm
  dorsal_tubercle: [4.2, 3.9, 0.0, 2.2, 1.1, 2.0]          # central slip insertion [CHOICE]
  lateral_tubercle: [4.2, 0.4, 5.6, 2.0, 1.8, 1.1]         # PCL insertion [ALLISON]
  palmar_lateral_tubercle: [3.2, -3.3, 4.8, 1.3, 1.1, 0.9] # ACL insertion [BRIEF]
  head:                       # DIP head, the same features less marked
    axis_x: 26.6              # DIP axis centre x -> MP length about 28 [BRIEF]
    axis_y: -0.2
    condyle_radius_radial: 2.8   # [ASH] scaled by the DIP/PIP thickness ratio 11.3/15.8 (MYO 1.75)
    condyle_radius_ulnar: 2.72
    condyle_offset_x_ulnar: 0.0
    coronal_radius: 2.8       # flatter than at the PIP -> groove depth 0.65 mm [CHOICE]
    condyle_z: 1.8
    half_width: 3.9           # head width 7.8 [MYO][CHOICE]
    concavity_radius: 2.2
    concavity_depth: 0.3
    concavity_offset: [-0.3, 0.4]
    # PCL origins on a 0.5 mm crescent inside the concavity, near the DIP axis, so the DIP
    # collaterals are close to isometric. Calibrated [CHOICE] to MODEL.md sec. 4: with the ORL
    # cut, the FDP flexes the DIP before the PIP. ORL-off PIP / DIP (deg) at 4.5 mm of pull, each
    # radius re-estimated (1.5, 1.0, 0.7 on the older DIP plate mesh): 1.5 -> 43.7 / 36.9 (the
    # ORL changed nothing), 1.0 -> 40.4 / 42.1, 0.7 -> 37.2 / 47.5, 0.5 -> 34.8 / 51.7; with the
    # ORL at 0.5: 41.1 / 41.6.
    ligament_arc_radius: 0.5

dp:
  length: 20.0              # lip to tip, target [BRIEF] (MYO 16.8)
  base_start_x: 1.4
  base_round: 1.2
  tip_x: 21.0               # distal tip of the tuft [BRIEF]
  tip_round: 2.5
  stations:                 # base 10.0 x 6.5, waist 5.4, tuft 7.4 wide and flat [MYO][CHOICE]
    - [ 1.4, 0.0, 10.0, 3.2, 3.3, 2.5]
    - [ 3.5, 0.0,  9.8, 3.2, 3.2, 2.6]
    - [ 7.0, 0.3,  6.4, 2.2, 2.0, 3.0]
    - [11.0, 0.3,  5.4, 1.9, 1.7, 3.2]
    - [15.0, 0.2,  6.0, 1.6, 1.5, 4.0]
    - [18.5, 0.0,  7.4, 1.4, 1.4, 4.0]
    - [21.0, 0.0,  7.0, 1.2, 1.2, 4.0]
  ungual_processes: [19.2, -0.4, 3.2, 1.6, 0.8, 1.0]   # lateral spines of the tuft (ellipsoids) [CHOICE]
  lip_end_angle: -70.0
  palmar_lip:
    - [0.9, -3.2, 2.4, 0.8]
    - [2.5, -3.3, 2.9, 0.9]
  # same features, less marked (protrusion 0.3-0.5 mm)
  dorsal_tubercle: [3.5, 2.8, 0.0, 1.8, 0.8, 1.6]          # terminal tendon insertion [CHOICE]
  lateral_tubercle: [3.2, 0.2, 4.5, 1.6, 1.4, 0.8]
  palmar_lateral_tubercle: [2.6, -2.5, 3.9, 1.0, 0.8, 0.7]
  palmar_tubercle: [4.8, -2.9, 0.0, 2.0, 0.8, 2.2]         # FDP insertion [CHOICE]

# Flexion recesses: the distal base (the part with x < base_zone in its own frame) is
# swept about the joint axis from 0 to range_deg of flexion (step step_deg) and subtracted
# from the proximal bone (subcondylar fossa), so that the joint can flex through its
# range without bone-bone interpenetration. Ranges: active PIP flexion about 100-110 deg,
# DIP 80-90 deg (typical normal range of motion). [CHOICE]
flexion_recess:
  # plate_tilt_deg / plate_from_deg: the subcondylar fossa the palmar plate hangs in, in deep
  # flexion: the plate tilted that far palmar about its hinge, carried along with the
  # distal base from that flexion angle to range_deg; plate_x_min (mm from the axis, x):
  # the fossa stops there, short of the A2 / A4 pulley and check-rein sites [CHOICE].
  # PIP tilt 15: the plate's free angle then rises evenly with flexion (CSG: at least 96 /
  # 104 / 112 deg about its hinge at PIP 90 / 95 / 100; tilt 30 needs 108 / 128 / 130, a
  # jump the sliding plate jams at, PIP 88 deg); the DIP fossa is bounded by x_min
  pip: {range_deg: 105.0, step_deg: 5.0, base_zone: 8.0,
        plate_tilt_deg: 15.0, plate_from_deg: 40.0, plate_x_min: -10.5}
  dip: {range_deg: 85.0, step_deg: 5.0, base_zone: 6.0,
        plate_tilt_deg: 30.0, plate_from_deg: 40.0, plate_x_min: -5.0}

palmar_plates:
  vp_pip:
    thickness: 2.0          # "thick" fibrocartilage plate, 2 mm distally [BOWERS]
    half_width: 4.4         # spans the neck (4.5) and most of the head (5.2) without wrapping it [BOWERS]
    dorsal_limit: 1.0       # plate stays palmar to y = axis_y - 1.0 - edge_drop (z/half_width)^2 [CHOICE]
    edge_drop: 2.0
    gap_to_lip_deg: 3.0     # angular gap to the MP palmar lip at extension (0.2-0.3 mm) [CHOICE]
    proximal_angle: -130.0  # proximal end of its rigid, fibrocartilaginous part about the PIP axis; the membranous part is the check reins [BOWERS][CHOICE]
  vp_dip:
    thickness: 1.5
    half_width: 3.4
    dorsal_limit: 0.8
    edge_drop: 1.5
    gap_to_lip_deg: 3.0
    proximal_angle: -165.0

# Ligament / tendon landmark placement (see MODEL.md sec. 4).
landmarks:
  ligament_offset: 0.0        # attachments are on the bone surface [CHOICE]
  orl_offset: 0.8             # ORL / terminal tendon lie 0.8 mm off the surface [CHOICE]
  pcl_arc_angles: {dorsal: 95.0, central: 150.0, palmar: 205.0}   # crescent [ALLISON]
  acl_arc: {angle: 240.0, radius_factor: 1.15}                   # just palmar to the PCL origin [BRIEF]
  pcl_insertion_pip: {dorsal: [4.6, 2.2], central: [4.4, 0.0], palmar: [3.6, -2.4]}  # MP frame x,y [ALLISON]
  pcl_insertion_dip: {dorsal: [3.4, 1.6], central: [3.3, 0.0], palmar: [2.8, -1.8]}  # DP frame x,y [ALLISON]
  check_rein_pip_x_from_axis: -11.0   # CR site on PP: palmar-lateral diaphysis at the A2 margin next to the joint [BOWERS][DOYLE]
  check_rein_dip_x_from_axis: -6.0    # corresponding site on the MP [CHOICE]
  a2_x_from_axis: -11.0               # CP10: distal edge of A2 [DOYLE]
  fdp_slider_x: 10.0                  # CP11 on the PP (slider point), same line as CP10 [CHOICE]
  fdp_offset_pp: 3.3                  # tendon centre palmar to the PP palmar surface (FDS under FDP) [AN]
  fdp_offset_mp: 1.5                  # palmar to the MP palmar surface [AN]
  fdp_offset_plate: 1.2               # palmar to the plate palmar surface -> PIP arm about 7.2, DIP 5.4 [AN]
  a4_x: [21.1, 17.5, 11.0, 6.5]       # CP4..CP7 on MP (distal to proximal), A4 at mid MP [DOYLE]
  # CP8/CP9 (A3 pulley) and CP2/CP3 (A5) about the joint axis, deg [DOYLE], on the plates' distal
  # parts: at -125 the proximal point of each turned with the distal bone into line with the next
  # point on the proximal bone (CP10 on PP, CP4 on MP), and the FDP moment arms collapsed in
  # flexion (PIP 7.8 -> 4.0 mm/rad at 30 -> 80 deg, DIP 4.7 -> 2.2 over 0 -> 60) against about
  # 7-8 and 5 mm [AN]; the finger then stalled short of PIP 90 deg
  plate_pulley_angles: {pip: [-88.0, -105.0], dip: [-75.0, -95.0]}
  fdp_insertion_x: 4.6                # CP1 on the DP palmar base [CHOICE]
  terminal_tendon: [1.0, 2.0]         # ORL point 1 on DP: x, |z|; placed orl_offset above the MP head dorsal surface (dorsal to the DIP axis) [CHOICE]
  orl_pp: [-11.0, 4.6]                # ORL point 10 on PP: x from axis, |z| (palmar-lateral, A2 level) [BRIEF]
  orl_mp_start: [-2.0, 1.2]           # ORL point 2 on MP, relative to the DIP axis (x, y) [CHOICE]
  orl_mp_end: [2.5, -3.0]             # ORL point 9 on MP, MP frame (x, y): palmar to the PIP axis [CHOICE]
  plate_normal_angle: -100.0          # point of the 0.1 N ACL-palmar replacement force [BRIEF]
  acl_palmar_angle: -110.0            # ACL palmar segment attachment on the plate margin [CHOICE]
  cr_attach_inset: 1.0                # CR attachments on the proximal end face, this far in from the lateral margins [BOWERS]
