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
    min_person_distance_m: 0.4662699475772325
    intimate_intrusions: 0
    personal_intrusions: 4
    intimate_time_s: 0.0
    personal_time_s: 5.799999999999964
    invalid_commands: 0
  robot_pose:
  - 5.136066987860453
  - -1.8916061101886759
  - -2.6405498743277174
  people:
  - - -2.5443703737685115
    - -2.037704405924923
  - - 1.0765186620028562
    - -1.860480282886308
  - - 9.821160137262833
    - 2.2209009149085364
  - - 0.6850385995674109
    - 3.251686964344475
  - - -5.736946016390336
    - -5.931067854921801
  last_front_scan_sum_m: 384.54988680407405
test2_crowd:
  metrics:
    complete: false
    time_s: 20.0
    distance_m: 17.71310311322004
    collided: false
    active_collisions: 0
    contact_samples: 0
    person_contact_samples: 0
    static_contact_samples: 0
    min_person_distance_m: 0.28376268428202966
    intimate_intrusions: 1
    personal_intrusions: 15
    intimate_time_s: 0.6200000000000002
    personal_time_s: 15.039999999999768
    invalid_commands: 0
  robot_pose:
  - -7.23212776421514
  - -6.638734159950688
  - -2.986511357966944
  people:
  - - -7.045593380443399
    - -2.332227650246906
  - - 2.907724814958475
    - -1.9180244748253787
  - - -4.70955665781118
    - -1.244578197173599
  - - -1.2247937005824643
    - -1.5582299764669394
  - - -5.4355221598928605
    - 0.46509203683258615
  last_front_scan_sum_m: 38.54790782928467
test3_indoor:
  metrics:
    complete: false
    time_s: 20.0
    distance_m: 8.605112432868449
    collided: true
    active_collisions: 1
    contact_samples: 506
    person_contact_samples: 0
    static_contact_samples: 506
    min_person_distance_m: 0.3926977766271601
    intimate_intrusions: 2
    personal_intrusions: 6
    intimate_time_s: 0.7400000000000003
    personal_time_s: 13.5399999999998
    invalid_commands: 0
  robot_pose:
  - -0.9666430231496846
  - 0.40473711637629856
  - 0.6875518977542532
  people:
  - - 0.005957944149791061
    - -0.11191500936752868
  - - -1.9342624729209466
    - -0.07682196325789804
  - - 0.7478098007848415
    - -0.38429134016051597
  - - -3.156369355583721
    - 3.4707165048006
  - - -5.513953538766173
    - -1.054386326897926
  last_front_scan_sum_m: 2044.4548591077328
training:
  metrics:
    complete: false
    time_s: 20.0
    distance_m: 2.7494187099444076
    collided: true
    active_collisions: 1
    contact_samples: 823
    person_contact_samples: 0
    static_contact_samples: 823
    min_person_distance_m: 0.33059890009407544
    intimate_intrusions: 1
    personal_intrusions: 9
    intimate_time_s: 1.4200000000000008
    personal_time_s: 14.93999999999977
    invalid_commands: 0
  robot_pose:
  - -0.9621706256685396
  - -8.019530087402703
  - 2.326917068892042
  people:
  - - -4.007752399928909
    - -0.4249126495644671
  - - 5.617636947426387
    - -0.5387938455463825
  - - 5.02330857984693
    - 0.41937009460629227
  - - -10.422190340973563
    - 0.3270110345203456
  - - -9.984942512585555
    - -0.06764012432600082
  last_front_scan_sum_m: 1530.4534852206707
