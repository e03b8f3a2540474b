# A board put down still in the six poses of an accelerometer calibration (each axis up once and down
# once), a few seconds each, turned by hand between them: what the dashboard's six-position
# walk-through and `ahrs-viz calibrate accel` take.
description: a board held still in the six accelerometer calibration poses
vehicle: board
start: {altitude_m: 0.75, heading_deg: 0}
segments:
  - still: {duration_s: 4}                                         # level
  - attitude: {roll_deg: 180, duration_s: 7}                       # upside down
  - attitude: {roll_deg: 0, pitch_deg: 90, duration_s: 7}          # nose up
  - attitude: {roll_deg: 0, pitch_deg: -90, duration_s: 7}         # nose down
  - attitude: {roll_deg: 90, pitch_deg: 0, duration_s: 7}          # right side down
  - attitude: {roll_deg: -90, pitch_deg: 0, duration_s: 7}         # left side down
  - attitude: {roll_deg: 0, pitch_deg: 0, duration_s: 5}
