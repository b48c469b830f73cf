# What `nrcgen analyze FILE` (and `nrcgen build FILE -o DIR`) must print for each file of
# this folder: stderr is exactly one line, `nrcgen: error: <FILE>: <message>`, where <FILE>
# is the path as given on the command line and <message> matches the regular expression
# below in full (re.fullmatch; single-quoted YAML keeps backslashes as they are).
# `<directory>` and `<missing>` are made by the test (see README.md), not files here.

# --- the file itself
<directory>: 'cannot read: is a directory'
<missing>: 'cannot read: No such file or directory'
empty.yaml: 'the file is empty \(expected a design mapping\)'
comment_only.yaml: 'the file is empty \(expected a design mapping\)'
binary_junk.bin: 'not UTF-8 text \(byte 0x89 at offset 0\)'
nul_byte.yaml: 'YAML syntax error: unacceptable character #x0000: special characters are not allowed'
top_level_list.yaml: 'must be a YAML mapping of design keys, not list'

# --- YAML syntax and loader limits
syntax_unclosed_list.yaml: "line 3, column 1: YAML syntax error: expected ',' or '\\]', but got '<stream end>'"
syntax_bad_indent.yaml: 'line 3, column 16: YAML syntax error: mapping values are not allowed here'
syntax_tab_indent.yaml: "line 3, column 1: YAML syntax error: found character '\\\\t' that cannot start any token"
duplicate_key.yaml: "line 15, column 3: YAML syntax error: duplicate key 'gamma'"
alias_bomb.yaml: 'line 9: more than 50 YAML aliases \(refused: an alias bomb or a file that is not a design\)'
alias_bomb_under_limit.yaml: 'the YAML expands to more than 10000 values through its aliases \(refused: an alias bomb or a file that is not a design\)'
recursive_alias.yaml: 'line 8: a recursive YAML alias \(refused: not a design\)'
deep_nesting.yaml: 'YAML nested too deeply \(refused: not a design\)'
huge_integer.yaml: 'YAML value cannot be read: Exceeds the limit \(4300 digits\) for integer string conversion: value has 5000 digits'
python_object_apply.yaml: "line 2, column 7: YAML syntax error: could not determine a constructor for the tag 'tag:yaml.org,2002:python/object/apply:os.system'"
python_object_new.yaml: "line 4, column 7: YAML syntax error: could not determine a constructor for the tag 'tag:yaml.org,2002:python/object/new:subprocess.Popen'"
python_name.yaml: "line 18, column 7: YAML syntax error: could not determine a constructor for the tag 'tag:yaml.org,2002:python/name:os.system'"

# --- keys and types
unknown_key.yaml: "plant\\.mdoes: unknown key 'mdoes'; valid keys: actuator_hz, delay_s, fit, frf, gain, modes, variants"
unknown_key_newline.yaml: "'kp\\\\nnrcgen: error: forged': unknown key 'kp\\\\nnrcgen: error: forged'; valid keys: accept, .*"
unknown_key_escape.yaml: "'\\\\x1b\\[2J\\\\x1b\\[31mred': unknown key '\\\\x1b\\[2J\\\\x1b\\[31mred'; valid keys: accept, .*"
unknown_key_cyrillic.yaml: "'pl\\\\u0430nt': unknown key 'pl\u0430nt'; valid keys: accept, .*"
missing_required.yaml: 'plant\.gain: missing required key'
string_for_number.yaml: "plant\\.gain: must be a number, not '1\\.0'"
yes_for_number.yaml: "tracking\\.kp: 'yes' is not a YAML 1\\.2 boolean \\(YAML 1\\.1 reads it as true\\): write true, or quote it for text"
date_for_number.yaml: 'sample_time_s: must be a number, not datetime\.date\(2026, 12, 14\)'
mapping_for_list.yaml: "plant\\.modes: must be a list, not \\{'freq_hz': 739\\.0, 'zeta': 0\\.01\\}"
float_word.yaml: 'fixed_point\.command\.word: must be an integer, not 16\.0'
name_number.yaml: 'name: must be a string, not 621'

# --- values
nan.yaml: 'tracking\.kp: must be a finite number, not nan'
inf.yaml: 'plant\.delay_s: must be a finite number, not inf'
negative_gain.yaml: 'plant\.gain: must be > 0, not -1\.0'
zero_sample_time.yaml: 'sample_time_s: must be > 0, not 0\.0'
zero_frequency.yaml: 'plant\.modes\[0\]\.freq_hz: must be > 0, not 0\.0'
negative_zeta.yaml: 'plant\.modes\[0\]\.zeta: must be in \(0, 1\), not -0\.01'
mode_at_nyquist.yaml: 'plant\.modes\[0\]\.freq_hz: must be below Nyquist \(1000 Hz for sample_time_s 0\.0005\), not 1000 Hz'
nrc_corner_above_nyquist.yaml: 'damping\.n: puts a corner at 22170 Hz, which must be below Nyquist \(16666\.7 Hz for sample_time_s 3e-05\), not 22170 Hz'
lowpass_above_nyquist.yaml: 'tracking\.lowpass_hz: must be below Nyquist \(16666\.7 Hz for sample_time_s 3e-05\), not 20000 Hz'
k_and_gamma.yaml: 'damping: give exactly one of k and gamma, not both'
neither_k_nor_gamma.yaml: 'damping: give exactly one of k and gamma, not neither'
gamma_above_one.yaml: 'damping\.gamma: gamma = k\*\|G\(0\)\| must be <= 1 \(above 1 the inner loop is unstable; set accept\.unstable_inner_loop: true to accept it\), not 1\.2'
k_above_one_over_gain.yaml: 'damping\.k: gamma = k\*\|G\(0\)\| must be <= 1 \(above 1 the inner loop is unstable; set accept\.unstable_inner_loop: true to accept it\), not 2'
word_0.yaml: 'fixed_point\.measured\.word: must be in 2\.\.64, not 0'
word_1.yaml: 'fixed_point\.command\.word: must be in 2\.\.64, not 1'
word_65.yaml: 'fixed_point\.reference\.word: must be in 2\.\.64, not 65'
word_1000.yaml: 'fixed_point\.coefficients\.word: must be in 2\.\.64, not 1000'
integer_above_word.yaml: 'fixed_point\.command\.integer: must be at most word \(16\), not 17'

# --- names (they become C and VHDL identifiers and file names)
name_c_keyword.yaml: "name: must not be a C or VHDL reserved word, not 'volatile'"
name_vhdl_keyword.yaml: "name: must not be a C or VHDL reserved word, not 'signal'"
name_main.yaml: "name: must not be a C or VHDL reserved word, not 'main'"
name_code.yaml: "name: must match \\[a-z\\]\\[a-z0-9_\\]\\{0,31\\}, not 'x; system\\(\"rm -rf /\"\\)'"
name_c_comment_end.yaml: "name: must match \\[a-z\\]\\[a-z0-9_\\]\\{0,31\\}, not 'a\\*/b'"
name_vhdl_comment.yaml: "name: must match \\[a-z\\]\\[a-z0-9_\\]\\{0,31\\}, not 'a--b'"
name_cyrillic.yaml: "name: must match \\[a-z\\]\\[a-z0-9_\\]\\{0,31\\}, not 'textbook_nr\\\\u0441'"
name_double_underscore.yaml: "name: must not contain '__' or end with '_' \\(illegal in VHDL\\), not 'textbook__nrc'"
name_too_long.yaml: "name: must match \\[a-z\\]\\[a-z0-9_\\]\\{0,31\\}, not 'a{33}'"
