"""Screenshots of standalone meshcat pages in headless Chromium, and pixel measures on them.

Used by tests/test_viz.py; also a script::

    python tests/browser_check.py page.html [--out shot.png] [--coverage]

prints the screenshot's size and its count of red pixels; with ``--coverage``, also the fraction
of the view that the scene covers (:func:`coverage`: pixels that differ from the same page with
every object of the scene removed, :func:`strip_scene`). Chromium flags: software WebGL, no
network (docs/visualisation.md).

The page's meshcat commands are base64 msgpack blobs in ``fetch("data:...")`` calls;
:func:`page_commands` decodes them, so tests can check what the page tells the viewer.
"""

from __future__ import annotations

import argparse
import base64
import os
import re
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import umsgpack
from PIL import Image

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Set (to 1) where a missing Chromium must fail the browser checks instead of skipping them.
REQUIRE_ENV = "QUADRUPED_DYN_REQUIRE_BROWSER"
#: One meshcat command of a standalone page (meshcat's zmqserver ``create_command``).
COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,(?P<data>[A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)
#: Scene nodes that meshcat's viewer makes itself (kept by :func:`strip_scene`).
VIEWER_NODES = ("/Cameras", "/Axes", "/Grid", "/Background", "/Lights")


def find_chromium() -> str | None:
    """Path of a Chromium executable ($CHROMIUM first, then the usual names), or None."""
    env = os.environ.get("CHROMIUM")
    if env and shutil.which(env):
        return shutil.which(env)
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def chromium_or_skip() -> str:
    """The Chromium executable; without one, skip the test, or fail it where required.

    CI (``.ci/run``) installs Chromium and sets :data:`REQUIRE_ENV`, so a browser check can
    never pass there by being skipped.
    """
    import pytest

    chromium = find_chromium()
    if chromium is None:
        msg = "no Chromium executable found (apt-get install -y chromium)"
        if os.environ.get(REQUIRE_ENV, "") not in ("", "0"):
            pytest.fail(f"{msg}; {REQUIRE_ENV} is set, so the browser check must run")
        pytest.skip(f"{msg}; CI installs it")
    return chromium


def _flags(profile: str, size: tuple[int, int], budget_ms: int) -> list[str]:
    return [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        f"--window-size={size[0]},{size[1]}",
        f"--virtual-time-budget={budget_ms}",
    ]


def screenshot(
    page: Path,
    out: Path,
    *,
    chromium: str,
    size: tuple[int, int] = (800, 600),
    budget_ms: int = 15000,
    timeout: float = 120.0,
) -> np.ndarray:
    """Render ``page`` headless and return the screenshot as an (H, W, 3) uint8 array."""
    page = Path(page).resolve()
    out = Path(out).resolve()
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        cmd = [chromium, *_flags(profile, size, budget_ms), f"--screenshot={out}", page.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, timeout=timeout, check=False)
    if not out.is_file():
        raise RuntimeError(
            f"chromium wrote no screenshot (exit {proc.returncode}): "
            f"{proc.stderr.decode(errors='replace')[-2000:]}"
        )
    return np.asarray(Image.open(out).convert("RGB"))


def dump_dom(page: Path, *, chromium: str, budget_ms: int = 15000, timeout: float = 120.0) -> str:
    """The page's DOM after its scripts ran (Chromium's ``--dump-dom``), as HTML text."""
    page = Path(page).resolve()
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        cmd = [chromium, *_flags(profile, (800, 600), budget_ms), "--dump-dom", page.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, timeout=timeout, check=False)
    dom = proc.stdout.decode(errors="replace")
    if proc.returncode != 0 or "<html" not in dom:
        raise RuntimeError(
            f"chromium dumped no DOM (exit {proc.returncode}): "
            f"{proc.stderr.decode(errors='replace')[-2000:]}"
        )
    return dom


def page_commands(html: str) -> list[dict]:
    """The meshcat commands embedded in a standalone page, decoded, in page order."""
    return [umsgpack.unpackb(base64.b64decode(m["data"])) for m in COMMAND.finditer(html)]


def strip_scene(html: str) -> str:
    """The same page with only the viewer's own nodes (camera, lights, background, axes, grid).

    Everything the scene drew (objects, their transforms and properties, the animation) is
    removed; what is overlaid in HTML stays. A screenshot of it is the empty view that
    :func:`coverage` compares with.
    """

    def keep(m: re.Match) -> str:
        cmd = umsgpack.unpackb(base64.b64decode(m["data"]))
        return m[0] if str(cmd.get("path", "")).startswith(VIEWER_NODES) else ""

    return COMMAND.sub(keep, html)


def coverage(img: np.ndarray, empty: np.ndarray) -> float:
    """Fraction of the view that the scene covers: :func:`changed_pixels` against the empty page."""
    return float(changed_pixels(img, empty).mean())


def screenshots(pages: dict[Path, Path], *, chromium: str, **kwargs) -> dict[Path, np.ndarray]:
    """:func:`screenshot` of several pages (page -> output file), two browsers at a time."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {
            page: pool.submit(screenshot, page, out, chromium=chromium, **kwargs)
            for page, out in pages.items()
        }
        return {page: fut.result() for page, fut in futures.items()}


def red_mask(img: np.ndarray) -> np.ndarray:
    """Mask of strongly red pixels (R > 180, G < 70, B < 70)."""
    img = img.astype(int)
    return (img[..., 0] > 180) & (img[..., 1] < 70) & (img[..., 2] < 70)


def red_pixels(img: np.ndarray) -> int:
    """Number of strongly red pixels (:func:`red_mask`)."""
    return int(np.sum(red_mask(img)))


def changed_pixels(img: np.ndarray, reference: np.ndarray, *, threshold: int = 60) -> np.ndarray:
    """Mask of pixels whose RGB differ from the reference by more than ``threshold`` (sum |Δ|)."""
    if img.shape != reference.shape:
        raise ValueError(f"image shapes differ: {img.shape} vs {reference.shape}")
    return np.abs(img.astype(int) - reference.astype(int)).sum(axis=-1) > threshold


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", type=Path)
    parser.add_argument("--out", type=Path, default=Path("screenshot.png"))
    parser.add_argument(
        "--coverage",
        action="store_true",
        help="also print the fraction of the view the scene covers (vs the emptied page)",
    )
    args = parser.parse_args(argv)
    chromium = find_chromium()
    if chromium is None:
        parser.error("no chromium found (apt-get install -y chromium)")
    if not args.coverage:
        img = screenshot(args.page, args.out, chromium=chromium)
        print(f"{args.out}: {img.shape[1]}x{img.shape[0]}, red pixels {red_pixels(img)}")
        return 0
    with tempfile.TemporaryDirectory(prefix="browser-check-") as tmp:
        empty_page = Path(tmp) / "empty.html"
        empty_page.write_text(strip_scene(args.page.read_text(encoding="utf-8")), encoding="utf-8")
        shots = screenshots(
            {args.page: args.out, empty_page: Path(tmp) / "empty.png"}, chromium=chromium
        )
    img = shots[args.page]
    print(
        f"{args.out}: {img.shape[1]}x{img.shape[0]}, red pixels {red_pixels(img)}, "
        f"coverage {coverage(img, shots[empty_page]):.4f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
