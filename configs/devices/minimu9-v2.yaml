# Pololu MinIMU-9 v2: L3GD20 gyro + LSM303DLHC accelerometer/magnetometer, on an Arduino over I2C.
# The seed's board. Units are the firmware's, so values can be copied from the sketch; see docs/devices.md.
name: minimu9-v2
description: Pololu MinIMU-9 v2 (L3GD20 + LSM303DLHC)
protocol: pololu            # the MinIMU-9 + Arduino AHRS sketch; firmware/ahrs_viz_raw speaks raw
baud: 115200
rate_hz: 50                 # the sketch's loop (the raw firmware: 100)
units: counts               # $RAW values are the sketch's AN counts and raw magnetometer counts
# The sketch's SENSOR_SIGN (gyro x,y,z, accel x,y,z, mag x,y,z): x forward, y right, z down.
# With the components on top use [1, -1, -1, -1, 1, 1, 1, -1, -1].
sensor_sign: [1, 1, 1, -1, -1, -1, 1, 1, 1]
mounting: "+x+y+z"          # the board in the vehicle (body FRD axis <- signed board axis)
gyroscope:
  gain_dps: 0.07            # °/s per count: L3GD20 at ±2000 °/s (70 mdps/digit)
  range_dps: 2000
  offset: [0, 0, 0]         # AN_OFFSET[0..2], counts: used until the board prints its own
accelerometer:
  # LSM303DLHC at the sketch's setting: CTRL_REG4_A is written 0x08 then 0x20, so FS = ±8 g with the
  # high-resolution bit cleared: 4 mg per count of the 12-bit reading (datasheet table 3), 1 g = 250.
  # The sketch itself assumes GRAVITY 256; the decoder corrects the z offset it prints for that.
  counts_per_g: 250
  range_g: 8
  offset: [0, 0, 0]         # AN_OFFSET[3..5], counts
magnetometer:
  # LSM303DLHC at its default gain (±1.3 gauss, datasheet table 3): 1100 counts/gauss on x and y,
  # 980 on z. Only $RAW counts use these: the sketch prints its own min/max-scaled c_magnetom.
  gain_ut: 0.090909         # µT per count on x, y: 100 / 1100
  gain_z_ut: 0.102041       # µT per count on z: 100 / 980
  # The sketch's M_X_MIN, M_Y_MIN, M_Z_MIN and M_X_MAX, M_Y_MAX, M_Z_MAX (the seed's board), raw counts
  min: [-421, -639, -238]
  max: [424, 295, 472]
