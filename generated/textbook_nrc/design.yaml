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
banks: []
damping:
  gamma: 1.0
  k: null
  n: 3.0
  taming_l: null
description: one mode at 739 Hz, zeta 0.01, g = 1; NRC n = 3, gamma = 1; PI tracker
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
  architecture: null
  clock_hz: null
name: textbook_nrc
noise:
  disturbance_density_per_sqrt_hz: null
  disturbance_rms: null
  seed: 0
  sensor_density_per_sqrt_hz: null
  sensor_rms: null
plant:
  actuator_hz: null
  delay_s: 0.0
  fit:
    actuator: true
    delay: true
    modes: null
  frf: null
  gain: 1.0
  modes:
  - freq_hz: 739.0
    weight: 1.0
    zeta: 0.01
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
  kp: 0.7
  lowpass_hz: null
  notches: []
  wi_hz: 28.0
vhdl:
  clock_hz: 40000000.0
