# SparkFun 9DOF Razor IMU (ITG-3200 gyro, ADXL345 accelerometer, HMC5883L magnetometer) with the
# Razor AHRS firmware (Peter Bartz et al.). The firmware's axes are x forward, y right, z down already.
name: razor-yprag
description: SparkFun 9DOF Razor IMU with the Razor AHRS firmware v1.4.2.1 (the ROS driver's #ox mode)
protocol: razor
baud: 57600
rate_hz: 50                 # the firmware's OUTPUT__DATA_INTERVAL of 20 ms
mounting: "+x+y+z"
gyroscope:
  gain_dps: 0.06957         # °/s per count of #G- lines: the firmware's GYRO_GAIN (ITG-3200)
  range_dps: 2000
accelerometer:
  counts_per_g: 256         # ADXL345 in full resolution, ±2 g (Sensors.ino: DATA_FORMAT 0x08): 3.9 mg per count;
  range_g: 2                # the firmware's GRAVITY 256: #YPRAG and #A- values are 1/256 g
razor:
  # Sent after connecting. The firmware (v1.4.2) starts in angles-only mode (#YPR=), which gives the
  # host nothing to fuse: ask for calibrated sensor frames as text (#osct) and streaming on (#o1).
  # Other modes: "#ot" (#YPR= angles only), "#osrt" (raw sensors); "#ox" (#YPRAG= angles + accel +
  # gyro, no magnetometer) exists only in firmware with the ROS driver's change (v1.4.2.1): the
  # razor-yprag profile. [] keeps the mode the firmware starts in.
  commands: ["#ox", "#o1"]
  command_delay_s: 1.0      # the board resets when the port opens; give it this long first
