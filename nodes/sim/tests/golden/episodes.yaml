test1_obstacles:
  metrics:
    complete: false
    time_s: 20.0
    distance_m: 4.220017748694624
    collided: true
    active_collisions: 1
    contact_samples: 741
    person_contact_samples: 0
    static_contact_samples: 741
    min_person_distance_m: 0.17697691460774773
    intimate_intrusions: 2
    personal_intrusions: 5
    intimate_time_s: 1.3000000000000007
    personal_time_s: 7.139999999999936
    invalid_commands: 0
  robot_pose:
  - 5.136066987860453
  - -1.8916061101886759
  - -2.6405498743277174
  people:
  - - -1.4962682541541148
    - -2.5063672082032125
  - - 2.61330753219645
    - -1.7938157609876104
  - - 10.045417800899063
    - 2.214042415606709
  - - -6.383793850679349
    - 2.2676028012927265
  - - -4.950683168820784
    - -6.777796658819543
  last_front_scan_sum_m: 386.9603240862489
test2_crowd:
  metrics:
    complete: false
    time_s: 20.0
    distance_m: 17.71310311322004
    collided: true
    active_collisions: 15
    contact_samples: 15
    person_contact_samples: 15
    static_contact_samples: 0
    min_person_distance_m: -0.017073037446105166
    intimate_intrusions: 6
    personal_intrusions: 11
    intimate_time_s: 3.800000000000003
    personal_time_s: 15.539999999999758
    invalid_commands: 0
  robot_pose:
  - -7.23212776421514
  - -6.638734159950688
  - -2.986511357966944
  people:
  - - -5.588351351675859
    - -3.1866149015188165
  - - 6.680151042465275
    - -1.6553883629447061
  - - -2.421470048449082
    - -0.48905318051582714
  - - -4.040561982823779
    - -0.31481535355808626
  - - -4.848315911915617
    - 1.077345585789819
  last_front_scan_sum_m: 72.5808744430542
test3_indoor:
  metrics:
    complete: false
    time_s: 20.0
    distance_m: 8.605112432868449
    collided: true
    active_collisions: 12
    contact_samples: 517
    person_contact_samples: 11
    static_contact_samples: 506
    min_person_distance_m: -0.01673572427711484
    intimate_intrusions: 4
    personal_intrusions: 6
    intimate_time_s: 9.859999999999879
    personal_time_s: 14.199999999999786
    invalid_commands: 0
  robot_pose:
  - -0.9666430231496846
  - 0.40473711637629856
  - 0.6875518977542532
  people:
  - - -7.719187715246779
    - 1.8626180792517877
  - - -1.6908505789380193
    - 0.023055392819570936
  - - 0.48955890822629267
    - -0.03938237378795724
  - - -3.959879876727482
    - 1.4420801401039147
  - - -4.328016793836585
    - -1.8493715622258398
  last_front_scan_sum_m: 2011.310335367918
training:
  metrics:
    complete: false
    time_s: 20.0
    distance_m: 2.7494187099444076
    collided: true
    active_collisions: 1
    contact_samples: 823
    person_contact_samples: 3
    static_contact_samples: 823
    min_person_distance_m: -2.7755575615628914e-16
    intimate_intrusions: 4
    personal_intrusions: 11
    intimate_time_s: 2.4200000000000017
    personal_time_s: 16.219999999999743
    invalid_commands: 0
  robot_pose:
  - -0.9621706256685396
  - -8.019530087402703
  - 2.326917068892042
  people:
  - - 0.3845523669434778
    - -0.24090500400088588
  - - 0.7711248840539445
    - -1.105248457361172
  - - 4.8623556619135995
    - 0.2006742196983397
  - - -10.786780699320373
    - 0.6679152232253935
  - - -10.78429835837422
    - -0.04973504538948707
  last_front_scan_sum_m: 1477.2559234797955
