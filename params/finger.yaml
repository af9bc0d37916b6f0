# The default finger model (left third digit): MODEL.md sections 1-4.
# Units: mm, N, s, g/cm^3, degrees. K in N (= E_inf * width * thickness), eps_star as a
# fraction (the reference table's 36.0 % is 0.360). Rest lengths and eps* come from
# `estimates:` (the estimate-ligaments output, MODEL.md sec. 3) where it gives them, else from
# `rest_lengths:` (mode range below).
name: finger
meshes: ../meshes
density:
  bone: 1.9      # g/cm^3, whole-bone density of phalanges (cortical ~1.9-2.0; cf. Dempster 1955)
  plate: 1.1     # g/cm^3, fibrocartilage
  slider: 1.0
mass_scale: 100         # quasi-static mass scaling (finger_sim/finger/builder.py). 1000 needs 2.6x fewer
                        # evaluations but is underdamped: PIP and DIP then trade angle in ~8 deg
                        # swings and a half-rate run differs by 8 deg; at 100 the curves are smooth
# normal: smooth -- the P1->P2 direction on faceted, thin curved overlaps jitters sideways
# (benchmarks/resolution.py); interpolated vertex normals give its smooth-surface limit.
contact: {stiffness: 1000, exponent: 1, damping: 1, normal: smooth}
# one pair's own values: --set contact.pairs.vp_dip.stiffness=500 (pairs pip, dip, vp_pip, vp_dip;
# enabled: false removes that pair)
# position_tol: Newton stops once its update moves every body < 2e-5 mm / rad (0.02 N at K = 1000
# N/mm, below the faceted contact force's own kinks; 35 % fewer force evaluations than 1e-6).
# max_newton 5, grow_newton 3: on the faceted force a step that needs more than 5 iterations
# rarely converges, so it is cut short and retried at a smaller dt (4, 5, 6 measured: 6.4k, 6.1k, 6.2k
# evaluation-equivalents, the mean of four initial dt), and dt grows only after a step that
# took <= 3; cache_margin 0.05 mm: each pair re-descends its trees once it moved 0.05 mm
# (contact time of a flexion 15.3 s; 0.01: 21.9 s, 0.03: 17.4 s, 0.1: 16.6 s; same results),
# a margin each pair then adapts within 0.025-0.2 mm to how fast it moves.
# jacobian hybrid, contact_stiffness analytic, stiffness_every 1, dt_max 0.01 s: each step's
# Jacobian has the contacts' full stiffness (with the sideways stiffness of turning normals,
# which the elements' analytic term lacks) as the exact derivative of each pair's faceted
# loads, from one overlap per pair (law.pair_stiffness), refreshed at every step. Measured over
# benchmarks/flexion.py --spread (six initial dt), mean force evaluations (range): finite
# differences (6 overlaps per pair) every 10 steps and after a failed one, dt_max 5e-3, as
# before: 4,365 (4,011-4,917), 265 refreshes; analytic every 10: 5,862 (one run off the path),
# every 3: 3,348, every 1: 2,700 (2,577-2,754), every Newton iteration: 2,817; every 1 with
# dt_max 0.01: 2,345 (2,147-2,720), 0.02: 2,497. Curves within 0.10 / 0.17 deg (PIP / DIP) and
# 0.20 N (FDP) of the old settings' over 0.5-11.5 mm of pull. residual_tol 2 (N, N mm): a step is done
# once its momentum balance is that close -- the size of the force's jump when one overlap
# piece splits in two, as the palmar plates do on their heads (1.3 N, 3 N mm measured).
# (residual_tol_moment, N mm, the torques' part when it should differ: 5 needs ~15 % fewer
# evaluations but moves the curves by 0.5 deg / 0.8 N, twice their spread over initial dt; 10:
# 20 % fewer, 1.7 deg.)
# dt_force 2e-4 s: a step that still fails at that size is stepped across with its best iterate
# (such a jump has no implicit solution). no_descent fail: a Newton iteration that finds no
# descent fails the step at once (continue: 6.8k evaluations, 336 refreshes). Together: 4.3-4.7k
# force evaluations and 220-250 stiffness refreshes instead of 36k evaluations; curves within
# 0.3 deg and 0.4 N of residual_tol 1's (7.9k evaluations) and of the old settings
# (benchmarks/flexion.py). The counts vary by ~10 % with the initial dt (a chaotic path
# across facet kinks): compare settings over several. retry_shrink 2 (a failed step retried at
# dt / 2, not / 4): 6.1-6.8k evaluations over three initial dt instead of 7.1-7.3k, same curves
# (PIP / DIP max 97.1 / 70.3 deg, FDP 120.8 N; measured before the DIP collaterals' origins
# moved, geometry.yaml). Every protocol re-run with it (scripts/all_protocols.sh): force-hold
# and pcl-dorsal-cut equilibria as before to 0.1 deg;
# estimate-ligaments' settles keep 4 (HELD_RETRY_SHRINK in protocols/estimate.py).
# stall_tol 4 (N, N mm): a failed step whose best iterate is within 4 is stepped across with
# it at any dt, not only below dt_force: of the failures, 60 % had stalled at 2-5 against
# residual_tol 2, on the facets' kinks, and their retries at dt / 2 stall the same way. It
# needs trust_rotation: radius (a Newton update turns a body by 0.01 mm at its radius, not
# 0.01 rad): without it 2 of 12 initial dt went down the flexion's other branch (the DIP lagging,
# 33 deg at PIP 60); with it 18 of 18 stay on this one, at 4.5k force evaluations on average
# against 5.7k (stall_tol 0), curves within the initial-dt spread (F at PIP 90 23.8-24.9 N).
# Looser is not free: residual_tol 4, or stopping Newton at the first non-descent within
# stall_tol, sent some runs down the other branch too. (That branch is the DIP plate catching,
# and a change to the force's last bits alone reaches it now and then: README.)
# The counts above were measured as each setting was chosen; with today's kernels and meshes
# the default flexion takes about 2,500 force evaluations and 3-5 s (benchmarks/flexion.py).
# t_end is a plain scene's end: the finger protocols set their own (the flexion's is its
# drive ramp's end).
integrator: {dt: 1.0e-4, dt_max: 1.0e-2, theta: 1.0, t_end: 2.0, output_dt: 0.02, position_tol: 2.0e-5,
             max_newton: 5, grow_newton: 3, cache_margin: 0.05, jacobian: hybrid, stiffness_every: 1,
             contact_stiffness: analytic, residual_tol: 2.0, dt_force: 2.0e-4, no_descent: fail, retry_shrink: 2, stall_tol: 4.0,
             trust_rotation: radius}
limits: {max_penetration: 1.0}
# plate hinges: penalty stiffness N/mm and N mm/rad; a plate carries < 20 N, so 3e4 N/mm holds
# its hinge to < 1e-3 mm without the 1e6 default's conditioning cost for the equilibrium solver
hinge: {stiffness: 3.0e4, rotational_stiffness: 1.0e6}
plate_force: 0.1         # N per side: the ACL palmar segment replaced by a force on the plate
ligaments:
  pip:
    pcl_dorsal:  {ulnar: {k: 306, eps_star: 0.360}, radial: {k: 290, eps_star: 0.310}}
    pcl_central: {ulnar: {k: 300, eps_star: 0.0484}, radial: {k: 281, eps_star: 0.0324}}
    pcl_palmar:  {ulnar: {k: 294, eps_star: 0.0322}, radial: {k: 271, eps_star: 0.0372}}
    acl_dorsal:  {ulnar: {k: 89, eps_star: 0.165}, radial: {k: 92, eps_star: 0.102}}
    check_rein:  {ulnar: {k: 73, eps_star: 0.374}, radial: {k: 73, eps_star: 0.259}}
  dip:
    pcl_dorsal:  {ulnar: {k: 117, eps_star: 0.271}, radial: {k: 114, eps_star: 0.235}}
    pcl_central: {ulnar: {k: 114, eps_star: 0.0196}, radial: {k: 111, eps_star: 0.0145}}
    pcl_palmar:  {ulnar: {k: 102, eps_star: 0.0206}, radial: {k: 102, eps_star: 0.0252}}
    acl_dorsal:  {ulnar: {k: 25, eps_star: 0.0742}, radial: {k: 27, eps_star: 0.0673}}
    check_rein:  {ulnar: {k: 40, eps_star: 0.156}, radial: {k: 40, eps_star: 0.115}}
orl: {ulnar: {k: 1500, eps_star: 0.0726}, radial: {k: 1500, eps_star: 0.0578}}
fdp: {k: 5000, eps_star: 0.01}
# Rest lengths and eps*: the mechanostat of MODEL.md sec. 3 on the rigidly posed bones (mode
# range): l_rest at PIP 30 / DIP 15 deg, l_max over a flexion to PIP 100 / DIP 80 deg, then
# eps* = 4 (l_max - l_rest) / (5 l_rest - l_max) and l0 = 4 l_rest / (eps* + 4) per ligament
# (one that is longest at rest keeps the table's eps* above). The table's eps* belong to the
# reference geometry; these belong to ours. Other modes: extended (zero strain at the
# assembled extended pose, the table's eps*); {mode: rest_pose, pip: 30, dip: 15} (strain
# eps*/4 there, the table's eps*). estimate-ligaments refines them on the simulated bones.
rest_lengths: {mode: range, pip: 30, dip: 15, range: {pip: 100, dip: 80}}
# The simulated estimates (`--protocol estimate-ligaments`, MODEL.md sec. 3 on this model's
# seated bones, held static at rest and along the range) replace the range mode's eps* and
# rest lengths while this file exists; an
# explicit --set or overlay still wins. The shipped file is that protocol's output on the
# default mesh; `--set protocols.estimate-ligaments.write=true` rewrites it, `--set
# estimates=null` runs without it. Why: the rigid poses put the PIP PCL central 0.15 mm
# longer at rest than the simulated joint, which seats the middle phalanx differently; with
# the range mode's l0 that segment never carried force in a flexion (0.115 N at rest now).
estimates: estimated_ligaments.yaml
# Runs start at the unloaded finger's rest (`--protocol rest` on this model: PIP 30.14, DIP
# 14.29 deg from the pose below); the FDP starts just taut there. DIP 13.8, not 14.0:
# posed at 14.0 the DIP plate's seat overlaps the MP head by 0.02 mm at the start.
pose: {pip: 30.1, dip: 13.8}
# flexion: the FDP slider pulled proximally by a displacement ramp (mm, mm/s). 5 mm/s is
# quasi-static up to full flexion (PIP 90 deg, DIP 62.6, 11.5 mm of pull): halving it moves
# PIP / DIP by at most 0.46 / 0.24 deg there, quartering it by 0.52 / 0.27 (scripts/
# rate_check.py --to-pip 90); a 10 % change of the initial step by 0.06 / 0.05. Past PIP 92
# the pull (40-85 N) crushes the pinched PIP plate and the PIP advances in stick-slip steps of
# about 1 deg that fall differently at each rate (1.4 / 1.6 deg; 0.4-0.5 deg with the initial
# step changed 10 %).
drive: {ramp: {rate: 5.0, end: 20.0, start_time: 0.1}}
load_ramp_s: 0.05       # s over which the plate forces are applied at the start
