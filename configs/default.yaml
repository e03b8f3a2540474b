# ahrs-viz defaults. A user's file given with --config overlays these keys (unknown keys are refused).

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
