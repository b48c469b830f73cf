# bad design: a list, not a mapping
- name: textbook_nrc
- sample_time_s: 30.0e-6
