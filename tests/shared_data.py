"""Where the tests and benchmarks find the public data that does not ship with the repository.

``$AHRS_VIZ_SHARED`` (default: ``shared`` beside the clone) holds ``data/broad/*.hdf5``, trials of
BROAD (github.com/dlaidig/broad, CC BY 4.0); README.md, "Test data", says how to place them. Without
it the tests that need it skip and say so. No pytest import: benchmarks/ use this too.
"""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHARED = Path(os.environ.get("AHRS_VIZ_SHARED", ROOT.parent / "shared"))
BROAD = SHARED / "data" / "broad"
HOW_TO = "see README.md, 'Test data', for the one command that places it"
