# The seed's Table 1 sensors behind a platform's hard and soft iron, and nothing else: an uncalibrated
# magnetometer (the disturbed profile's iron, without its magnet and taps), to fit a calibration from
# and check it against the known distortion (tests/test_calibration_evidence.py).
description: Table 1 sensors with an uncalibrated magnetometer (hard and soft iron only)

gyroscope:
  range_dps: 1000
  resolution_dps: 1.2e-4
  bias_dph: 15
  bias_instability_dph: 5
  temperature_shift_dps_per_c: 2.0e-4
  scale_factor_ppm: 150
  g_sensitivity_dph_per_g: 3
  g2_sensitivity_dph_per_g2: 0.6
  noise_density_dps_rthz: 1.6666667e-3
  misalignment_urad: 35.355339

accelerometer:
  range_g: 70
  resolution_mps2: 8.2e-5
  bias_mps2: 9.81e-3
  bias_instability_mps2: 9.81e-3
  temperature_shift_mps2_per_c: 9.81e-4
  scale_factor_ppm: 300
  noise_density_mps2_rthz: 3.6666667e-3
  misalignment_urad: 70.710678

magnetometer:
  range_nt: 200000
  resolution_nt: 0.024
  bias_nt: 20
  bias_instability_nt: 4
  temperature_shift_nt_per_c: 20.0e-4
  scale_factor_ppm: 500
  noise_density_nt_rthz: 0.7
  misalignment_urad: 8485.2814
  hard_iron_ut: [12.0, -7.5, 4.0]       # a magnetised screw or battery nearby
  soft_iron: [[1.06, 0.03, -0.02], [0.03, 0.95, 0.01], [-0.02, 0.01, 1.01]]

thermometer:
  warmup_c: 5
  warmup_time_s: 300
  noise_c: 0.01
  resolution_c: 0.01

speed:                                  # not in the Table: the aircraft's GPS speed (boards get none)
  rate_hz: 5                            # a u-blox-class receiver's velocity, 5 updates a second, held
  noise_mps: 0.1                        # 1σ per update (receivers quote 0.05 to 0.1 m/s)
