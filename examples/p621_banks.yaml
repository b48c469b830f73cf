# design.yaml — the input of `nrcgen build`, `nrcgen analyze`, `nrcgen simulate`.
# This file is the contract: every key below must be accepted with this meaning.
# Extensions are welcome (documented, validated); renames are not.
# Units: Hz and seconds at the file's edge; the code works in rad/s inside.

name: p621_banks            # [a-z][a-z0-9_]{0,31}, not a C or VHDL reserved word:
                            # prefixes every generated file and symbol
description: P-621.1CD stage, NRC + PI with two notches, NRC banks n = 4, 6, 8, 10 selectable at run time   # free text
sample_time_s: 30.0e-6      # FPGA control-loop period (33.3 kHz)

plant:                      # G(s) = g * [sum_m w_m wm^2/(s^2 + 2 zeta_m wm s + wm^2)] / sum_m w_m * wact/(s + wact) * exp(-s tau)
  gain: 0.5236              # g = G(0), the plant DC gain (measured units per command unit)
  modes:                    # the first mode is the dominant resonance w1 the NRC is tuned to
    - {freq_hz: 739.0,  zeta: 0.0148}                # weight (relative residue) defaults to 1
    - {freq_hz: 983.0,  zeta: 0.0128, weight: 0.132}
    - {freq_hz: 2050.0, zeta: 0.010,  weight: 0.032}
    - {freq_hz: 2600.0, zeta: 0.020,  weight: 0.020}
  actuator_hz: 1155.0       # optional first-order actuator/amplifier low-pass (omit for none)
  delay_s: 142.0e-6         # optional pure delay (ADC, sensor filtering, computation)
                            # A modal model chosen to resemble the paper's stage (Sec. V-B: first mode
                            # 739 Hz, second 983 Hz, higher modes from 2 kHz, actuator lag and delay),
                            # not its identified response; weights and dampings are chosen. kp is
                            # tuned so that the sampled loop crosses over at 280 Hz as in the paper
                            # (Sec. V-D); the other figures differ. `nrcgen analyze`, sampled loop
                            # (float or fixed-point controller) beside the paper's experiment:
                            #   GM 5.64 dB (paper 6 dB), PM 57.27 deg (paper 59 deg),
                            #   +-1 dB 821.8 Hz (paper 845 Hz), +-3 dB 857.4 Hz (paper 895 Hz),
                            #   with the shared-mac HDL's 1.28 us latency in the loop (without
                            #   it: PM 57.21 deg, +-1 dB 821.1 Hz, +-3 dB 857 Hz);
                            # the continuous loop: GM 5.65 dB, PM 56.45 deg at 292.8 Hz,
                            # +-1 dB 624.9 Hz, +-3 dB 851.8 Hz. Neither meets the paper's targets
                            # GM >= 6 dB, PM >= 60 deg (Sec. IV-A-1).

damping:                    # NRC: C_d(s) = k (s - wa)/(s + wa) * [wl/(s + wl)]
  n: 8.0                    # wa = n * w1 (the paper's n = 8: it meets the ideal one-mode rule
                            # n >= 2(sqrt2 + zeta) = 2.86, yet on this plant the first-mode pair
                            # is not completely damped: zeta_d = 0.234)
  k: 1.9095                 # give exactly one of k and gamma; gamma = k * G(0)  (here 0.99981)
  # gamma: 0.999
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

banks:                      # (extension, issue 17) run-time coefficient banks: bank 0 is the design
                            # above (n = 8), these are banks 1, 2, 3; each a partial damping: and/or
                            # tracking: override, analysed and proven like a design of its own, all
                            # on one datapath (the widest formats); the C selects one with
                            # p621_banks_select(s, bank), the HDL with its bank input (docs/banks.md)
  - {name: n4,  damping: {n: 4.0}}
  - {name: n6,  damping: {n: 6.0}}
  - {name: n10, damping: {n: 10.0}}
                            # `nrcgen analyze` (sampled loop, quantized controller, shared-mac
                            # latency): GM / PM / +-3 dB of n = 8 (nominal) 5.64 dB / 57.27 deg /
                            # 857.4 Hz, n = 4 5.04 / 63.64 / 886.9, n = 6 5.65 / 59.69 / 869.1,
                            # n = 10 5.57 / 55.64 / 849.7; error bounds 0.813-0.845 LSB. Only
                            # nrc_alpha differs between the banks: the tracking chain is shared (its
                            # formats as p621_nrc's), the NRC nodes grow 1-2 bits; switches at least
                            # 2 samples apart are proven (the dwell), |u_fixed - u_float| <= 0.94
                            # LSB across them. Switching in the loop on a 107 Hz sine: the largest
                            # command jump 440 LSB (n4 -> nominal). Synthesis (bench/hardware.py,
                            # yosys synth_xilinx) against bank 0 alone: shared-mac 4 DSP48E1, 179
                            # LUT, 218 FF, 3 BRAM (172 / 216 / 4); node-per-cycle 46 DSP, 2264 LUT,
                            # 506 FF (2260 / 504).
