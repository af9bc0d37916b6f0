# estimated by finger-sim --protocol estimate-ligaments (MODEL.md section 3)
# converged: True (tol 0.001); iteration 5: largest relative change of eps* or l0: 4.70e-04 (pip_pcl_central_ulnar); 0 of 22 ligaments at or above 0.001
# run: finger-sim run params/finger.yaml --protocol estimate-ligaments (default mesh; 6 iterations of 7 held settles, 200 s on one core)
ligaments:
  pip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.222199
        rest_length: 5.917338
      radial:
        eps_star: 0.221733
        rest_length: 5.916937
    pcl_central:
      ulnar:
        eps_star: 0.001474
        rest_length: 7.120016
      radial:
        eps_star: 0.001594
        rest_length: 7.091761
    pcl_palmar:
      ulnar:
        eps_star: 0.117789
        rest_length: 5.214781
      radial:
        eps_star: 0.115775
        rest_length: 5.217219
    acl_dorsal:
      ulnar:
        eps_star: 0.250342
        rest_length: 3.91241
      radial:
        eps_star: 0.246721
        rest_length: 3.9153
    check_rein:
      ulnar:
        eps_star: 0.450576
        rest_length: 5.061227
      radial:
        eps_star: 0.453392
        rest_length: 5.075527
  dip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.302254
        rest_length: 3.922846
      radial:
        eps_star: 0.298798
        rest_length: 3.917117
    pcl_central:
      ulnar:
        eps_star: 0.013029
        rest_length: 5.262734
      radial:
        eps_star: 0.013188
        rest_length: 5.253732
    pcl_palmar:
      ulnar:
        eps_star: 0.049824
        rest_length: 4.359133
      radial:
        eps_star: 0.049461
        rest_length: 4.359367
    acl_dorsal:
      ulnar:
        eps_star: 0.106218
        rest_length: 3.615477
      radial:
        eps_star: 0.10581
        rest_length: 3.615765
    check_rein:
      ulnar:
        eps_star: 0.352317
        rest_length: 1.981691
      radial:
        eps_star: 0.352302
        rest_length: 1.982037
orl:
  ulnar:
    eps_star: 0.024284
    rest_length: 39.238636
  radial:
    eps_star: 0.023951
    rest_length: 39.280624
