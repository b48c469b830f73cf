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
  gamma: 0.999
  k: null
  n: 8.0
  taming_l: null
description: P-621.1CD stage from its measured response; NRC + PI with two notches,
  two load cases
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
name: p621_frf
noise:
  disturbance_density_per_sqrt_hz: null
  disturbance_rms: null
  seed: 621
  sensor_density_per_sqrt_hz: null
  sensor_rms: 0.02
plant:
  actuator_hz: 1154.9763263412092
  delay_s: 0.0001419987969571702
  fit:
    actuator: true
    delay: true
    modes: null
  frf:
    added_delay_s: 0.0
    file: plant_frf.csv
    sha256: ab0bd146dba088d87a156da685d17f722525530adf6ee997a194547fa6f65aca
  gain: 0.523682901942771
  modes:
  - freq_hz: 739.008666009146
    weight: 1.0
    zeta: 0.014818140422013976
  - freq_hz: 983.0357604669207
    weight: 0.13200448130625508
    zeta: 0.01280142972337036
  - freq_hz: 2050.023898737886
    weight: 0.03200520446690491
    zeta: 0.009997090930649042
  - freq_hz: 2600.0839044527743
    weight: 0.020014907527103845
    zeta: 0.020000987382813636
  variants:
  - delay_add_s: null
    first_mode_scale: 0.9
    gain_scale: null
    mode_freq_scale: null
    name: load_090
    plant: null
    zeta_scale: null
  - delay_add_s: null
    first_mode_scale: 0.75
    gain_scale: null
    mode_freq_scale: null
    name: load_075
    plant: null
    zeta_scale: null
requirements:
  bandwidth_1db_hz: null
  bandwidth_3db_hz: null
  error_bound_command_lsb: 1.0
  gain_margin_db: 6.0
  peak_syn_db: null
  peak_tyr_db: null
  phase_margin_deg: 60.0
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
