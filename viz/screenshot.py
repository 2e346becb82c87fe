"""Render an exported viewer page to a PNG with headless Chromium (WebGL in software, no GPU needed).

Used by ``shoulder-pin view --screenshot``, ``tools/screenshot_viewer.py`` and the browser tests. The
page is loaded from a ``file://`` URL with networking features off and a throw-away profile.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from shoulder_pin.errors import ScreenshotError

__all__ = ["CHROMIUM_CANDIDATES", "ScreenshotError", "find_chromium", "html_screenshot"]

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable (``$SHOULDER_PIN_CHROMIUM`` first), or None."""
    for name in (os.environ.get("SHOULDER_PIN_CHROMIUM"),) + CHROMIUM_CANDIDATES:
        if name and (found := shutil.which(name)):
            return found
    return None


def html_screenshot(html_path: str | os.PathLike, png_path: str | os.PathLike, size: tuple[int, int] = (900, 700),
                    *, chromium: str | None = None, budget_ms: int = 5000, timeout_s: float = 120.0) -> Path:
    """Screenshot ``html_path`` into ``png_path`` (``size`` = width, height [px]); returns the PNG path.

    ``budget_ms`` of virtual time lets the page's WebGL draw before the capture.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise ScreenshotError("no Chromium found (tried $SHOULDER_PIN_CHROMIUM, "
                              f"{', '.join(CHROMIUM_CANDIDATES)}); install it, e.g. apt-get install chromium")
    html_path, png_path = Path(html_path).resolve(), Path(png_path).resolve()
    if not html_path.is_file():
        raise ScreenshotError(f"page not found: {html_path}")
    with tempfile.TemporaryDirectory(prefix="shoulder_pin_chromium_") as profile:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--disable-default-apps", "--mute-audio",
               f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
               f"--virtual-time-budget={budget_ms}", "--run-all-compositor-stages-before-draw",
               f"--screenshot={png_path}", html_path.as_uri()]
        try:
            proc = subprocess.run(cmd, capture_output=True, timeout=timeout_s, check=False)
        except subprocess.TimeoutExpired:
            raise ScreenshotError(f"Chromium did not finish within {timeout_s:g} s rendering {html_path}") from None
    if proc.returncode != 0 or not png_path.is_file():
        err = proc.stderr.decode("utf-8", errors="replace").strip().splitlines()[-5:]
        raise ScreenshotError(f"Chromium failed (exit {proc.returncode}) rendering {html_path}: {' | '.join(err)}")
    return png_path
