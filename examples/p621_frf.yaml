# design.yaml with a MEASURED plant (issue 16): the stage as a frequency response, not a model.
# examples/p621_frf.csv stands in for a dynamic-signal-analyser export: the p621_nrc plant
# "measured" with 0.5 % / 0.3 deg noise by examples/p621_frf_generate.py (no measured file of the
# stage can be shipped). The frequency-domain analyses (margins, bandwidths, peaks, the Nyquist
# count) run on its points; the closed loop, Table I and the limit cycles on the modal model
# fitted to it when the design is loaded (plant.fit; `nrcgen fit examples/p621_frf.csv` prints
# the same fit and its residual per band). docs/measured-plant.md says what is neglected.

name: p621_frf
description: P-621.1CD stage from its measured response; NRC + PI with two notches, two load cases
sample_time_s: 30.0e-6

plant:
  frf: p621_frf.csv         # freq_hz, magnitude_db, phase_deg; 1 Hz .. 20 kHz, 2000 points
                            # gain (G(0)) is read from the data's low-frequency end; modes,
                            # actuator and delay are fitted (plant.fit: modes chosen from the data)
  variants:                 # the same controller on loaded stages (the paper's eta, Sec. III-B; a
    - {name: load_090, first_mode_scale: 0.90}       # change to a measured plant is a change to
    - {name: load_075, first_mode_scale: 0.75}       # its fitted model)
                            # `nrcgen analyze`, sampled loop with the fixed-point controller and the
                            # shared-mac HDL's latency: on the data GM 5.63 dB, PM 56.74 deg,
                            # +-1 dB 824.6 Hz, +-3 dB 859.9 Hz (on the fitted model: 5.63, 57.32,
                            # 822.1, 857.5); load_090: 5.47 dB, 54.29 deg, 410.6 / 774.3 Hz;
                            # load_075: 5.20 dB, 47.42 deg, 93.64 / 395.4 Hz (the worst case).

requirements:               # the paper's targets (Sec. IV-A-1) and the command error budget
  gain_margin_db: 6.0
  phase_margin_deg: 60.0
  error_bound_command_lsb: 1.0

noise:                      # the measured floor of the paper's Table I: Table I shows both
  sensor_rms: 0.02          # white sensor noise at the ADC (measured units)
  seed: 621

damping:                    # NRC: C_d(s) = k (s - wa)/(s + wa) * [wl/(s + wl)]
  n: 8.0                    # wa = n * w1 (the paper's n = 8: it meets the ideal one-mode rule
                            # n >= 2(sqrt2 + zeta) = 2.86, yet on this plant the first-mode pair
                            # is not completely damped: zeta_d = 0.234)
  gamma: 0.999              # k = gamma / G(0), G(0) read from the data's low-frequency end: its
                            # uncertainty (+-0.05 % here) is gamma's too, and 0.9998 would allow
                            # gamma > 1 on the stage (nrcgen analyze warns); 0.999 keeps it below
  taming_l: null            # optional: wl = l * w1 (tamed NRC)

tracking:                   # C_t(s) = kp (1 + wi/s) * prod(N_i(s)) * wlp/(s + wlp)
  kp: 1.1257                # the paper prints kp = 298.3569: its tracker sees the error in other units
                            # (a factor of about 1/265 the paper does not give); 1.1257 is that kp in this plant's units
  wi_hz: 28.0               # 0 or omitted: no integrator
  notches:                  # N(s) = ((s/wN)^2 + s/(q_num wN) + 1)/((s/wN)^2 + s/(q_den wN) + 1)
    - {freq_hz: 1000.0, q_num: 1.1,  q_den: 1.0}
    - {freq_hz: 2600.0, q_num: 12.0, q_den: 10.0}
  lowpass_hz: 5000.0        # optional

discretization:
  method: tustin            # tustin | zoh | matched
  prewarp_hz: null          # tustin only: prewarp every section at this frequency; null: plain Tustin
                            # (per-section overrides, e.g. a notch at its own centre, are an extension)

fixed_point:                # LabVIEW FPGA FXP semantics: <signed, word length, integer word length>
  reference: {signed: true, word: 20, integer: 4}   # integer word length counts the sign bit
  measured:  {signed: true, word: 20, integer: 4}   # the ADC sample
  command:   {signed: true, word: 16, integer: 4}   # the DAC word; the command saturates to it
  coefficients: {word: 25}                          # integer bits chosen per coefficient
  signals: {max_word: 48}                           # internal nodes: MSBs from the range proof
  input_bounds: null        # optional {reference: A, measured: B}: |input| <= bound (physical units);
                            # default: the full range of each input format
  rounding: round-half-even # truncate | round-half-up | round-half-even
  overflow: saturate        # saturate | wrap
  error_budget_lsb: 1.0     # guaranteed max |u_fixed - u_float| at the command, in command LSBs

targets: [c, vhdl, verilog]
vhdl:
  clock_hz: 40.0e6          # FPGA clock: latency and the per-sample cycle budget are checked against it
hardware:                   # (extension) the HDL architecture; clock_hz may be given here instead
  architecture: shared-mac  # shared-mac (one multiply-accumulate unit) | node-per-cycle | null (default:
                            # the shared-mac when it fits the sample period)
