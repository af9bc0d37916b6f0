# estimated by finger-sim --protocol estimate-ligaments (MODEL.md section 3)
# converged: False (tol 0.001); iteration 8: largest relative change of eps* or l0: 3.45e-03 (dip_pcl_central_radial); 5 of 22 ligaments at or above 0.001
# run: finger-sim run params/finger.yaml --protocol estimate-ligaments (default mesh; 9 flexions, 35 min on one core)
ligaments:
  pip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.231831
        rest_length: 5.903227
      radial:
        eps_star: 0.232735
        rest_length: 5.903248
    pcl_central:
      ulnar:
        eps_star: 0.018883
        rest_length: 7.087617
      radial:
        eps_star: 0.018611
        rest_length: 7.062681
    pcl_palmar:
      ulnar:
        eps_star: 0.164672
        rest_length: 5.153333
      radial:
        eps_star: 0.164237
        rest_length: 5.155622
    acl_dorsal:
      ulnar:
        eps_star: 0.313985
        rest_length: 3.850183
      radial:
        eps_star: 0.313814
        rest_length: 3.850773
    check_rein:
      ulnar:
        eps_star: 0.504873
        rest_length: 4.998485
      radial:
        eps_star: 0.511129
        rest_length: 5.011857
  dip:
    pcl_dorsal:
      ulnar:
        eps_star: 0.366368
        rest_length: 3.864652
      radial:
        eps_star: 0.37085
        rest_length: 3.851975
    pcl_central:
      ulnar:
        eps_star: 0.019735
        rest_length: 5.253629
      radial:
        eps_star: 0.020065
        rest_length: 5.244109
    pcl_palmar:
      ulnar:
        eps_star: 0.080677
        rest_length: 4.3259
      radial:
        eps_star: 0.08072
        rest_length: 4.325667
    acl_dorsal:
      ulnar:
        eps_star: 0.140979
        rest_length: 3.585194
      radial:
        eps_star: 0.14105
        rest_length: 3.584922
    check_rein:
      ulnar:
        eps_star: 0.447521
        rest_length: 1.938376
      radial:
        eps_star: 0.446359
        rest_length: 1.939981
orl:
  ulnar:
    eps_star: 0.035171
    rest_length: 39.071597
  radial:
    eps_star: 0.034704
    rest_length: 39.120178
