# estimated by finger-sim --protocol estimate-ligaments (MODEL.md section 3)
# converged: True (tol 0.001); iteration 6: largest relative change of eps* or l0: 4.95e-04 (pip_pcl_central_radial); 0 of 22 ligaments at or above 0.001
# run: finger-sim run params/finger.yaml --protocol estimate-ligaments --set protocols.estimate-ligaments.write=true (default mesh; 7 iterations of 7 held settles, 295 s on one core)
ligaments:
  pip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.2222045
        rest_length: 5.917326
      radial:
        eps_star: 0.2217314
        rest_length: 5.916936
    pcl_central:
      ulnar:
        eps_star: 0.001473746
        rest_length: 7.120019
      radial:
        eps_star: 0.001598622
        rest_length: 7.091751
    pcl_palmar:
      ulnar:
        eps_star: 0.117736
        rest_length: 5.214862
      radial:
        eps_star: 0.1157819
        rest_length: 5.217215
    acl_dorsal:
      ulnar:
        eps_star: 0.2502733
        rest_length: 3.912507
      radial:
        eps_star: 0.2467196
        rest_length: 3.915316
    check_rein:
      ulnar:
        eps_star: 0.45054
        rest_length: 5.061245
      radial:
        eps_star: 0.4533943
        rest_length: 5.075508
  dip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.171641
        rest_length: 3.807549
      radial:
        eps_star: 0.1591801
        rest_length: 3.818546
    pcl_central:
      ulnar:
        eps_star: 0.01489716
        rest_length: 4.372716
      radial:
        eps_star: 0.01559803
        rest_length: 4.371057
    pcl_palmar:
      ulnar:
        eps_star: 0.0155848
        rest_length: 3.96752
      radial:
        eps_star: 0.01603715
        rest_length: 3.96659
    acl_dorsal:
      ulnar:
        eps_star: 0.03032079
        rest_length: 4.08446
      radial:
        eps_star: 0.03073544
        rest_length: 4.083649
    check_rein:
      ulnar:
        eps_star: 0.3555307
        rest_length: 1.980176
      radial:
        eps_star: 0.3548854
        rest_length: 1.981213
orl:
  ulnar:
    eps_star: 0.02439999
    rest_length: 39.23326
  radial:
    eps_star: 0.02407193
    rest_length: 39.27614
