# estimated by finger-sim --protocol estimate-ligaments (MODEL.md section 3)
# converged: True (tol 0.001); iteration 5: largest relative change of eps* or l0: 4.70e-04 (pip_pcl_central_ulnar); 0 of 22 ligaments at or above 0.001
# run: finger-sim run params/finger.yaml --protocol estimate-ligaments (default mesh; 6 iterations of 7 held settles, 200 s on one core)
ligaments:
  pip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.2221989
        rest_length: 5.917338
      radial:
        eps_star: 0.2217334
        rest_length: 5.916937
    pcl_central:
      ulnar:
        eps_star: 0.001473933
        rest_length: 7.120016
      radial:
        eps_star: 0.001593873
        rest_length: 7.091761
    pcl_palmar:
      ulnar:
        eps_star: 0.1177887
        rest_length: 5.214781
      radial:
        eps_star: 0.1157746
        rest_length: 5.217219
    acl_dorsal:
      ulnar:
        eps_star: 0.2503419
        rest_length: 3.91241
      radial:
        eps_star: 0.2467211
        rest_length: 3.9153
    check_rein:
      ulnar:
        eps_star: 0.4505759
        rest_length: 5.061227
      radial:
        eps_star: 0.4533921
        rest_length: 5.075527
  dip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.3022536
        rest_length: 3.922846
      radial:
        eps_star: 0.2987984
        rest_length: 3.917117
    pcl_central:
      ulnar:
        eps_star: 0.01302875
        rest_length: 5.262734
      radial:
        eps_star: 0.01318763
        rest_length: 5.253732
    pcl_palmar:
      ulnar:
        eps_star: 0.04982353
        rest_length: 4.359133
      radial:
        eps_star: 0.04946136
        rest_length: 4.359367
    acl_dorsal:
      ulnar:
        eps_star: 0.106218
        rest_length: 3.615477
      radial:
        eps_star: 0.1058095
        rest_length: 3.615765
    check_rein:
      ulnar:
        eps_star: 0.3523168
        rest_length: 1.981691
      radial:
        eps_star: 0.3523016
        rest_length: 1.982037
orl:
  ulnar:
    eps_star: 0.0242841
    rest_length: 39.23864
  radial:
    eps_star: 0.0239515
    rest_length: 39.28062
