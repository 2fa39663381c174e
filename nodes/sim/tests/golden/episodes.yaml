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
    min_person_distance_m: 0.35288345227172024
    intimate_intrusions: 1
    personal_intrusions: 7
    intimate_time_s: 0.4400000000000001
    personal_time_s: 6.719999999999945
    invalid_commands: 0
  robot_pose:
  - 5.136066987860453
  - -1.8916061101886759
  - -2.6405498743277174
  people:
  - - -1.6616673247580482
    - -2.1449607744608348
  - - 3.8215453155059174
    - -0.8715837192308723
  - - 9.570709485666313
    - 2.251824747257026
  - - -9.5203557401987
    - 2.468059256414161
  - - -8.164830804668089
    - -5.484991197170521
  last_front_scan_sum_m: 316.55334043875337
test2_crowd:
  metrics:
    complete: false
    time_s: 20.0
    distance_m: 17.71310311322004
    collided: true
    active_collisions: 6
    contact_samples: 6
    person_contact_samples: 6
    static_contact_samples: 0
    min_person_distance_m: -0.00486673392818332
    intimate_intrusions: 4
    personal_intrusions: 14
    intimate_time_s: 2.0600000000000014
    personal_time_s: 13.359999999999804
    invalid_commands: 0
  robot_pose:
  - -7.23212776421514
  - -6.638734159950688
  - -2.986511357966944
  people:
  - - -3.96470319996762
    - -2.4807790855878498
  - - 3.836728412086212
    - -1.6997609416928274
  - - -1.063662578422614
    - -3.359683451255897
  - - 0.36440246951351407
    - -0.6922792680059384
  - - -2.0615068948999875
    - 0.06284335248730426
  last_front_scan_sum_m: 105.07159948348999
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
    min_person_distance_m: 0.12282123753825008
    intimate_intrusions: 4
    personal_intrusions: 6
    intimate_time_s: 1.740000000000001
    personal_time_s: 13.899999999999793
    invalid_commands: 0
  robot_pose:
  - -0.9666430231496846
  - 0.40473711637629856
  - 0.6875518977542532
  people:
  - - 0.03093572702924787
    - -0.11006990381743244
  - - -1.936058684916317
    - -0.07642454637938266
  - - 0.7496183124198634
    - -0.3802596676398543
  - - -3.613389988350764
    - 2.3287606056412007
  - - -5.409490626230509
    - -1.129327085753526
  last_front_scan_sum_m: 2006.3316718041897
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
    min_person_distance_m: 0.3251486491788309
    intimate_intrusions: 3
    personal_intrusions: 11
    intimate_time_s: 1.540000000000001
    personal_time_s: 16.83999999999973
    invalid_commands: 0
  robot_pose:
  - -0.9621706256685396
  - -8.019530087402703
  - 2.326917068892042
  people:
  - - -2.7780741380913843
    - -0.4738551559738705
  - - 5.877077819365783
    - -0.674855143768623
  - - 4.002584740933819
    - 0.6040737841927692
  - - -11.018050369444055
    - 0.9573308338735773
  - - -10.654331981100176
    - -0.38160669998470664
  last_front_scan_sum_m: 1517.662209481001
