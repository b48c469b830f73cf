accept:
  fmax_shortfall: false
  latency_overrun: false
  unstable_inner_loop: false
analysis:
  load_eta:
  - 0.75
  - 0.5
  pade_order: null
  target_bandwidth_hz: null
banks:
- damping:
    n: 4.0
  name: n4
- damping:
    n: 6.0
  name: n6
- damping:
    n: 10.0
  name: n10
damping:
  gamma: null
  k: 1.9095
  n: 8.0
  taming_l: null
description: P-621.1CD stage, NRC + PI with two notches, NRC banks n = 4, 6, 8, 10
  selectable at run time
discretization:
  method: tustin
  prewarp_hz: null
  sections: {}
fixed_point:
  coefficients:
    word: 25
  command:
    integer: 4
    signed: true
    word: 16
  error_budget_lsb: 1.0
  input_bounds: null
  measured:
    integer: 4
    signed: true
    word: 20
  nrc_structure: auto
  overflow: saturate
  reference:
    integer: 4
    signed: true
    word: 20
  rounding: round-half-even
  signals:
    max_word: 48
hardware:
  architecture: shared-mac
  clock_hz: null
name: p621_banks
noise:
  disturbance_density_per_sqrt_hz: null
  disturbance_rms: null
  seed: 0
  sensor_density_per_sqrt_hz: null
  sensor_rms: null
plant:
  actuator_hz: 1155.0
  delay_s: 0.000142
  fit:
    actuator: true
    delay: true
    modes: null
  frf: null
  gain: 0.5236
  modes:
  - freq_hz: 739.0
    weight: 1.0
    zeta: 0.0148
  - freq_hz: 983.0
    weight: 0.132
    zeta: 0.0128
  - freq_hz: 2050.0
    weight: 0.032
    zeta: 0.01
  - freq_hz: 2600.0
    weight: 0.02
    zeta: 0.02
  variants: []
requirements:
  bandwidth_1db_hz: null
  bandwidth_3db_hz: null
  error_bound_command_lsb: null
  gain_margin_db: null
  peak_syn_db: null
  peak_tyr_db: null
  phase_margin_deg: null
  resonant_damping_ratio: null
sample_time_s: 3.0e-05
targets:
- c
- vhdl
- verilog
tracking:
  integrator_limit: null
  kp: 1.1257
  lowpass_hz: 5000.0
  notches:
  - freq_hz: 1000.0
    q_den: 1.0
    q_num: 1.1
  - freq_hz: 2600.0
    q_den: 10.0
    q_num: 12.0
  wi_hz: 28.0
vhdl:
  clock_hz: 40000000.0
