# The seed's Table 1 (shared/seed, line ~1395): error parameters of the gyroscope, accelerometer and
# magnetometer, in the Table's own units. See docs/simulator.md for how each is modelled.
#
# - "bias", "temperature_shift", "scale_factor", "g_sensitivity", "misalignment": 1σ of constants
#   drawn per axis at the start of each run (the Table's "constant and long term bias stability" etc.).
# - "bias_instability" over "bias_instability_time_s": the Table's short-term bias stability over
#   300 s, a random walk of the bias (it moves by that much, 1σ, in that time).
# - "noise_density": the square root of the Table's noise PSD, e.g. √((0.1/60)² (°/s)²/Hz) =
#   (0.1/60) °/s/√Hz = 0.1 °/√h angle random walk.
# - "range": the Table's input range. "resolution" is not in the Table: a 24-bit converter over the
#   range, far below the noise. The Table's 50 Hz bandwidth is not modelled (the noise is white up to
#   half the sample rate).
# - misalignment 50/√2 µrad per off-diagonal element: each axis is tilted by 50 µrad (rms).
description: the seed's Table 1 sensor errors (gyroscope, accelerometer, magnetometer)

gyroscope:
  range_dps: 1000                       # ±1000 °/s
  resolution_dps: 1.2e-4                # 2000 °/s / 2^24
  bias_dph: 15                          # 15/3600 °/s
  bias_instability_dph: 5               # 5/3600 °/s over 300 s
  bias_instability_time_s: 300
  temperature_shift_dps_per_c: 2.0e-4   # (°/s)/°C about 25 °C
  temperature_reference_c: 25
  scale_factor_ppm: 150
  g_sensitivity_dph_per_g: 3            # 3/3600 (°/s)/g
  g2_sensitivity_dph_per_g2: 0.6        # 0.6/3600 (°/s)/g²
  noise_density_dps_rthz: 1.6666667e-3  # √((0.1/60)² (°/s)²/Hz): 0.1 °/√h
  misalignment_urad: 35.355339          # 50/√2

accelerometer:
  range_g: 70                           # ±70 × 9.81 m/s²
  resolution_mps2: 8.2e-5               # 140 g / 2^24
  bias_mps2: 9.81e-3                    # 1 mg
  bias_instability_mps2: 9.81e-3        # over 300 s
  bias_instability_time_s: 300
  temperature_shift_mps2_per_c: 9.81e-4 # (m/s²)/°C about 25 °C
  temperature_reference_c: 25
  scale_factor_ppm: 300
  noise_density_mps2_rthz: 3.6666667e-3 # √((0.22/60)² (m/s²)²/Hz): 0.22 m/s/√h
  misalignment_urad: 70.710678          # 100/√2

magnetometer:
  range_nt: 200000                      # 2e5 nT = 200 µT
  resolution_nt: 0.024                  # 4e5 nT / 2^24
  bias_nt: 20
  bias_instability_nt: 4                # over 300 s
  bias_instability_time_s: 300
  temperature_shift_nt_per_c: 20.0e-4   # nT/°C about 25 °C
  temperature_reference_c: 25
  scale_factor_ppm: 500
  noise_density_nt_rthz: 0.7            # √(0.7² nT²/Hz)
  misalignment_urad: 8485.2814          # 12000/√2
  hard_iron_ut: [0, 0, 0]               # not in the Table: a calibrated magnetometer
  soft_iron: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]

thermometer:                            # not in the Table
  warmup_c: 5                           # the board warms 5 °C above the air...
  warmup_time_s: 300                    # ...with a 300 s time constant
  noise_c: 0.01
  resolution_c: 0.01

speed:                                  # not in the Table: the aircraft's GPS speed (boards get none)
  rate_hz: 5                            # a u-blox-class receiver's velocity, 5 updates a second, held
  noise_mps: 0.1                        # 1σ per update (receivers quote 0.05 to 0.1 m/s)
