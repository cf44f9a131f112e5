"""What the service processes import: the heavy packages stay out where nothing uses them.

Resident memory per service is a target of the performance issue (<= 150 MB). Measured on the
development machine beyond NumPy: ``scipy.optimize`` ~50 MB (with ``scipy.linalg``,
``scipy.sparse``, ``scipy.special``), ``scipy.ndimage`` ~30 MB (with ``scipy.special``), OpenCV
~17 MB. Each check runs in a fresh interpreter.
"""

import subprocess
import sys

import pytest

HEAVY = ("scipy.optimize", "scipy.linalg", "scipy.ndimage", "scipy.special", "cv2")


def _imported(code: str) -> set[str]:
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return set(out.stdout.split())


@pytest.mark.parametrize(
    "module",
    [
        "anytimefusion.method.calibration",
        "anytimefusion.method.tracking",
        "anytimefusion.evaluation.track_metrics",
        "anytimefusion.io.messages",
        "anytimefusion.method.geometry",
        "services.store.app",
        "services.calibration.app",
        "services.nmea.app",
    ],
)
def test_importing_pulls_in_no_heavy_package(module):
    assert _imported(f"import {module}") == set()


def test_ipm_and_fusion_import_scipy_optimize_at_start_for_the_lens_refit():
    # least_squares (ipm.camera_rays): imported with the module, not on the first frame
    for module in ("services.ipm.app", "services.fusion.app"):
        assert _imported(f"import {module}") == {"scipy.optimize", "scipy.linalg", "scipy.special"}


def test_opencv_is_loaded_when_a_png_is_decoded():
    code = (
        "import numpy as np\n"
        "from anytimefusion.io.messages import decode_label_png, encode_label_png\n"
        "a = np.arange(12, dtype=np.uint8).reshape(3, 4)\n"
        "assert (decode_label_png(encode_label_png(a)) == a).all()\n"
    )
    assert _imported(code) == {"cv2"}
