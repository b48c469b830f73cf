# bad design: a key indented under a scalar
name: textbook_nrc
  sample_time_s: 30.0e-6
