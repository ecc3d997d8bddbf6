"""Headless Chromium with the network cut off (every host name resolves to nothing): what a person sees offline.
`look(page, tmp)` returns the page's title after its scripts ran (the pages report "ok N charts M images", or what
failed, in their title) and a screenshot; tests skip when Chromium is absent (.ci/run installs it when it can)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

OFFLINE = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--allow-file-access-from-files", "--virtual-time-budget=8000"]


def browser() -> str:
    b = shutil.which("chromium") or shutil.which("chromium-browser")
    if b is None:
        pytest.skip("chromium is not installed and could not be installed here (.ci/run installs the Debian "
                    "package `chromium` when it can)")
    return b


def look(page: Path, tmp: Path, width: int = 1300, height: int = 2400) -> tuple[str, str, Path]:
    """(title, DOM, screenshot) of ``page`` opened offline at ``width`` × ``height`` px."""
    b, uri = browser(), Path(page).resolve().as_uri()
    dom = subprocess.run([b, *OFFLINE, f"--user-data-dir={tmp / 'a'}", f"--window-size={width},{height}",
                          "--dump-dom", uri], capture_output=True, text=True, timeout=180).stdout
    title = dom.split("<title>", 1)[1].split("</title>", 1)[0] if "<title>" in dom else "no title"
    shot = tmp / f"shot-{width}.png"
    subprocess.run([b, *OFFLINE, f"--user-data-dir={tmp / 'b'}", f"--screenshot={shot}",
                    f"--window-size={width},{height}", uri], capture_output=True, timeout=180)
    return title, dom, shot


def not_blank(shot: Path) -> float:
    """The fraction of the screenshot's pixels that are not the page background (white)."""
    import matplotlib.image as mpimg
    import numpy as np

    img = mpimg.imread(shot)[..., :3]
    return float(np.mean(np.any(img < 0.97, axis=-1)))
