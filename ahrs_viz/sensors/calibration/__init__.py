"""Sensor calibration: models, fits and the record the pipeline's calibration stage applies.

Pure functions and small frozen records; no I/O (files: :mod:`ahrs_viz.sensors.calibration_store`).
The records are in :mod:`.models`, the fits beside them in :mod:`.mag`, :mod:`.gyro` and :mod:`.accel`;
this package hands them all on, so ``from ahrs_viz.sensors import calibration as cal`` reaches each.
All values are in the sample model's units and axes (body FRD; µT, rad/s, m/s²): a calibration is
applied after a decoder has scaled counts to SI units and remapped the sensor axes.

- Magnetometer: hard and soft iron, ``m_cal = S · (m_raw − h)``, by the least-squares ellipsoid
  specific fit of Li & Griffiths (2004) (:func:`fit_ellipsoid`) or by the MinIMU-9 sketch's
  min/max method (:func:`fit_minmax`), with a fit residual, the field magnitude and a coverage score
  (:func:`sphere_coverage`); a fit is refused with :class:`CalibrationError` when the samples cover
  too little of the sphere.
- Gyroscope: bias from automatically detected still periods (:func:`ahrs_viz.rest.detect_rest`,
  :func:`fit_gyro_bias`, or live: :class:`RestBiasLearner`), and with temperature data a per-axis linear bias over temperature (the
  seed's Table 1 "bias temperature shift").
- Accelerometer: six-position bias and scale (:func:`fit_six_position`, :func:`fit_accel_from_rest`)
  and :class:`SixPositionSession`, the step-by-step helper a GUI drives.
- :class:`Calibration` bundles them: ``apply(sample)`` and the vectorised ``apply_data(data)``;
  ``to_profile()`` / ``from_profile()`` are the device profile's YAML sections (docs/calibration.md).
"""

from .accel import (
    POSE_TOLERANCE_DEG,
    POSES,
    Pose,
    SessionStatus,
    SixPositionSession,
    classify_pose,
    fit_accel_from_rest,
    fit_six_position,
)
from .gyro import (
    LEARN_G_TOLERANCE,
    LEARN_MAX_BIAS,
    LEARN_MAX_SPEED,
    LEARN_MIN_REST_S,
    LEARN_WINDOW_S,
    MIN_TEMP_SPAN_C,
    RestBiasLearner,
    fit_gyro_bias,
)
from .mag import (
    COVERAGE_CELLS,
    MAG_METHODS,
    MAX_AXIS_RATIO,
    MAX_RESIDUAL,
    MIN_COVERAGE,
    MIN_MAG_SAMPLES,
    Coverage,
    coverage_cells,
    fit_ellipsoid,
    fit_minmax,
    heading_errors,
    sphere_coverage,
)
from .models import (
    AccelCalibration,
    Calibration,
    CalibrationError,
    GyroCalibration,
    MagCalibration,
    accel_to_board,
    accel_to_profile,
    calibration_from_parts,
    compose_accel,
    compose_mag,
    gyro_to_profile,
    gyro_with_offset,
    mag_to_board,
    mag_to_profile,
    merge_sections,
)

__all__ = [
    "AccelCalibration",
    "COVERAGE_CELLS",
    "Calibration",
    "CalibrationError",
    "Coverage",
    "GyroCalibration",
    "LEARN_G_TOLERANCE",
    "LEARN_MAX_BIAS",
    "LEARN_MAX_SPEED",
    "LEARN_MIN_REST_S",
    "LEARN_WINDOW_S",
    "MAG_METHODS",
    "MAX_AXIS_RATIO",
    "MAX_RESIDUAL",
    "MIN_COVERAGE",
    "MIN_MAG_SAMPLES",
    "MIN_TEMP_SPAN_C",
    "MagCalibration",
    "POSES",
    "POSE_TOLERANCE_DEG",
    "Pose",
    "RestBiasLearner",
    "SessionStatus",
    "SixPositionSession",
    "accel_to_board",
    "accel_to_profile",
    "calibration_from_parts",
    "classify_pose",
    "compose_accel",
    "compose_mag",
    "coverage_cells",
    "fit_accel_from_rest",
    "fit_ellipsoid",
    "fit_gyro_bias",
    "fit_minmax",
    "fit_six_position",
    "gyro_to_profile",
    "gyro_with_offset",
    "heading_errors",
    "mag_to_board",
    "mag_to_profile",
    "merge_sections",
    "sphere_coverage",
]
