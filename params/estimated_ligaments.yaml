# estimated by finger-sim --protocol estimate-ligaments (MODEL.md section 3)
# converged: True (tol 0.001); iteration 5: largest relative change of eps* or l0: 5.59e-04 (dip_pcl_central_radial); 0 of 22 ligaments at or above 0.001
# run: finger-sim run params/finger.yaml --protocol estimate-ligaments --set protocols.estimate-ligaments.write=true (default mesh; 6 iterations of 7 held settles, 119 s on one core)
ligaments:
  pip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.222203
        rest_length: 5.917327
      radial:
        eps_star: 0.2217262
        rest_length: 5.916948
    pcl_central:
      ulnar:
        eps_star: 0.001472679
        rest_length: 7.120019
      radial:
        eps_star: 0.001598744
        rest_length: 7.091757
    pcl_palmar:
      ulnar:
        eps_star: 0.1177593
        rest_length: 5.21483
      radial:
        eps_star: 0.1157556
        rest_length: 5.217253
    acl_dorsal:
      ulnar:
        eps_star: 0.2503002
        rest_length: 3.912478
      radial:
        eps_star: 0.2466923
        rest_length: 3.915346
    check_rein:
      ulnar:
        eps_star: 0.4505517
        rest_length: 5.06124
      radial:
        eps_star: 0.4533726
        rest_length: 5.075539
  dip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.1713631
        rest_length: 3.807827
      radial:
        eps_star: 0.1588979
        rest_length: 3.818805
    pcl_central:
      ulnar:
        eps_star: 0.01491765
        rest_length: 4.372654
      radial:
        eps_star: 0.01562353
        rest_length: 4.371019
    pcl_palmar:
      ulnar:
        eps_star: 0.01604436
        rest_length: 3.966917
      radial:
        eps_star: 0.01595528
        rest_length: 3.966686
    acl_dorsal:
      ulnar:
        eps_star: 0.03073704
        rest_length: 4.08384
      radial:
        eps_star: 0.03072232
        rest_length: 4.083682
    check_rein:
      ulnar:
        eps_star: 0.3557004
        rest_length: 1.979958
      radial:
        eps_star: 0.355276
        rest_length: 1.981194
orl:
  ulnar:
    eps_star: 0.02440963
    rest_length: 39.23326
  radial:
    eps_star: 0.02406202
    rest_length: 39.27625
