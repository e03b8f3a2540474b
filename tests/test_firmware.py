"""The companion Arduino sketch compiles (with Debian's arduino-mk and arduino-core-avr, where installed)."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKETCH = ROOT / "firmware" / "ahrs_viz_raw"
ARDUINO_MK = Path("/usr/share/arduino/Arduino.mk")
UNO_FLASH = 32256  # bytes an Uno's bootloader leaves for the sketch


@pytest.mark.skipif(
    not ARDUINO_MK.exists() or shutil.which("make") is None,
    reason="needs Debian's arduino-mk and arduino-core-avr (apt-get install arduino-mk)",
)
def test_raw_firmware_compiles_for_an_uno(tmp_path):
    work = tmp_path / "ahrs_viz_raw"
    shutil.copytree(SKETCH, work)
    r = subprocess.run(["make", f"OBJDIR={tmp_path / 'build'}"], cwd=work, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert list((tmp_path / "build").glob("*.hex"))
    assert "ahrs_viz_raw.ino" not in r.stderr, r.stderr  # no warnings in our own code
    size = re.search(r"Program:\s+(\d+) bytes", r.stdout)
    assert size and int(size.group(1)) < UNO_FLASH


def test_raw_firmware_prints_what_the_raw_decoder_reads():
    from ahrs_viz.sensors.protocols.raw import ID_INTERVAL, ID_PREFIX

    text = (SKETCH / "ahrs_viz_raw.ino").read_text()
    assert '"$RAW,%lu,%d,%d,%d,%d,%d,%d,%d,%d,%d"' in text
    assert f'"{ID_PREFIX.decode()} v1 board="' in text and f"ID_PERIOD_MS {int(ID_INTERVAL * 1000)}UL" in text
    for board in ("minimu9-v2", "minimu9-v3", "minimu9-v5"):
        assert f'"{board}"' in text and (ROOT / "configs" / "devices" / f"{board}.yaml").exists()
