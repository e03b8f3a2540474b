# A board turned by hand through every orientation, the way a magnetometer is calibrated: a full turn
# about down, then tipped a quarter turn nose up, a full turn, tipped again, ... (each axis pointing up
# and down once), with short pauses. About 75 s; `ahrs-viz calibrate mag` fits from it.
description: a board turned through every orientation, for magnetometer calibration
vehicle: board
start: {altitude_m: 0.75, heading_deg: 0}
segments:
  - still: {duration_s: 2}
  - rates: {r_dps: 45, duration_s: 8}   # level, a full turn
  - rates: {q_dps: 45, duration_s: 2}   # nose up
  - rates: {r_dps: 45, duration_s: 8}
  - rates: {q_dps: 45, duration_s: 2}   # upside down
  - rates: {r_dps: 45, duration_s: 8}
  - rates: {q_dps: 45, duration_s: 2}   # nose down
  - rates: {r_dps: 45, duration_s: 8}
  - rates: {p_dps: 45, duration_s: 2}   # on its side
  - rates: {r_dps: 45, duration_s: 8}
  - rates: {p_dps: 90, duration_s: 2}   # on its other side
  - rates: {r_dps: 45, duration_s: 8}
  - rates: {q_dps: 30, p_dps: 30, r_dps: 30, duration_s: 12}   # tumbling between
  - still: {duration_s: 3}
