# A ball (r = 5 mm) in a concave spherical socket (radius gap 0.3 mm), pressed with 10 N.
# Expected rest: K x = 10 N -> x = 0.01 mm, centred.
name: socket
# position_tol: Newton stops once its update moves the ball < 2e-5 mm (0.02 N at K = 1000 N/mm):
# the faceted contact force is only piecewise smooth below that scale. residual_tol: or once the
# momentum residual is below 0.02 N / N mm, the facets' own force noise on this ball (1e-2 N).
# jacobian: hybrid adds the contact's geometric stiffness (F / gap = 32 N/mm sideways here), by
# default as the exact derivative of the faceted loads (contact_stiffness: analytic); without it
# Newton overshoots sideways above dt ~ 3e-4 s. Together: 1 s simulated in 430-510 steps and
# 6.6-7.5k force evaluations (40-55 s) over initial dt 0.99-1.02e-3 s, against 2,812 steps and
# 46k evaluations in one run with the analytic Jacobian (benchmarks/settle.py; those figures are
# from finite differences of the stiffness and an older kernel: now 418 steps, 6,236
# evaluations, 9.5 s, and with contact_stiffness: fd 425 steps, 6,070 evaluations, 10.4 s). The count is chaotic in the initial dt: the ball settles onto facet
# kinks, and an earlier code's 154 steps / 1,029 evaluations at dt 1e-3 was a lucky draw (6.2-7.3k
# at the neighbouring dt).
integrator: {dt: 1.0e-3, dt_max: 1.0e-2, theta: 1.0, t_end: 0.02, output_dt: 0.001, position_tol: 2.0e-5,
             residual_tol: 0.02, jacobian: hybrid}
bodies:
  socket:
    mesh: {primitive: socket, radius: 8, inner_radius: 5.3, subdivisions: 4}
    fixed: true
  ball:
    mesh: {primitive: sphere, radius: 5, subdivisions: 4}
    density: 1.9
    position: [0.05, -0.03, -0.28]
contacts:
  - {name: ball_socket, bodies: [ball, socket], stiffness: 1000, exponent: 1, damping: 1, normal: smooth}
loads:
  - {type: point_force, body: ball, point: [0, 0, 0], direction: [0, 0, -1], frame: world, value: 10}
