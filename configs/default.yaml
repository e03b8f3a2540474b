# ahrs-viz defaults. A user's file given with --settings FILE overlays these keys (demo, replay, live;
# an unknown key, a wrong type or a value out of range is refused, naming the file, the key and the value).

# Filter used unless --filter says otherwise; "default" is the recommended one (see `ahrs-viz filters`).
filter: default

dashboard:
  pose_hz: 60           # 3D pose updates per second at most, sent as samples arrive (1 to 240)
  refresh_hz: 30        # instrument and status updates per second, whatever the sample rate (1 to 120)
  history_seconds: 60   # how far back the history (plots) reaches (1 to 3600)
  plot_hz: 10           # plot and theory-panel updates per second (1 to 30)
  plot_window_s: 20     # the plots' initial window, s (2 to 3600; at most history_seconds)
  model: aircraft       # aircraft or board
  declination_deg: null # magnetic declination, degrees east (null: unknown; the compass shows no true heading)
  compare: []           # filters to run beside the main one from the start, as translucent ghosts
  profile_folders: []   # besides the current folder (and the --config file's), where the Calibrate tab may save

replay:
  folders: []           # folders the recordings browser lists besides recordings/ (shipped and ./recordings);
                        # the GUI's export writes into the first. ~ is expanded; relative: under the current folder
  compare: [dcm]        # filters compared with the main one when a replay opens (the seed's DCM by default)
  speed: 1.0            # playback speed, 0.1 to 10
  loop: true            # start again at the end

# Where the device is (latitude and longitude in degrees, east positive; altitude in metres above the
# WGS-84 ellipsoid; date as YYYY-MM-DD, null: today), e.g. {lat_deg: 52.51, lon_deg: 13.33, alt_m: 50}.
# The World Magnetic Model then gives the declination (true heading beside magnetic) and the expected
# field. --location LAT,LON[,ALT_M[,DATE]] overrides it.
location: null
