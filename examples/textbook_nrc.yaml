# The paper's analytic case (Sec. III): one undamped-ish mode, g = 1, n = 3, gamma = 1, PI only.
# n = 3 >= 2(sqrt2 + zeta) = 2.848: the resonant pair is completely damped (split on the real axis).
name: textbook_nrc
description: one mode at 739 Hz, zeta 0.01, g = 1; NRC n = 3, gamma = 1; PI tracker
sample_time_s: 30.0e-6

plant:
  gain: 1.0
  modes:
    - {freq_hz: 739.0, zeta: 0.01}

damping:
  n: 3.0
  gamma: 1.0

tracking:
  kp: 0.7
  wi_hz: 28.0

targets: [c, vhdl, verilog]  # no hardware key: the shared-mac when it fits, at 40 MHz
