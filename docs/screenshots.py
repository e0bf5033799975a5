"""Screenshots of the built documentation at a laptop and a phone width, and a code-overflow check.

Build the pages first (``python -m sphinx -W -b html docs docs/_build/html``),
then::

    python docs/screenshots.py [--html docs/_build/html] [--out docs/_screenshots]
                               [--widths 1280 390] [--height 900] [--full] [PAGE ...]

For every page (default: every top-level page, the gallery and the
notebooks; ``PAGE`` is a path under ``--html`` such as ``performance.html``)
it writes ``OUT/NAME-WIDTH.png`` with headless Chromium (Debian's
``chromium`` package: ``apt-get install -y chromium``) and prints, per width,
the code blocks and tables that are wider than their box at that width,
which is what makes a reader scroll sideways. Light and dark are both
checked at the laptop width (``NAME-WIDTH-dark.png``), since furo follows
the system's colour scheme. ``--full`` makes the screenshots as tall as the
page instead of one window.

Exit status 0 when no code block overflows at the first (laptop) width, 1
otherwise, 2 when Chromium is not found.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Marks every <pre> and table whose content is wider than its box and puts the
# count in the title; Chromium's --dump-dom then prints it.
PROBE = """
<script>
window.addEventListener("load", function () {
  var wide = [];
  document.querySelectorAll("article pre, article table").forEach(function (el) {
    var box = el.closest(".highlight, .table-wrapper, div.output, div.cell_output") || el;
    if (el.scrollWidth > box.clientWidth + 1) {
      var text = (el.innerText || "").split("\\n").sort(function (a, b) {
        return b.length - a.length; })[0];
      wide.push(el.tagName.toLowerCase() + ": " + text.slice(0, 90));
    }
  });
  var meta = document.createElement("meta");
  meta.name = "controlarm-overflow";
  meta.content = JSON.stringify(wide);
  document.head.appendChild(meta);
});
</script>
"""


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    return None


def _run(browser: str, args: list[str], *, dark: bool = False) -> subprocess.CompletedProcess:
    profile = tempfile.mkdtemp(prefix="controlarm-chromium-")
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
    ]
    if dark:
        flags.append("--force-dark-mode")
        flags.append("--blink-settings=preferredColorScheme=0")
    try:
        return subprocess.run(
            [browser, *flags, *args], capture_output=True, text=True, timeout=120, check=False
        )
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def overflowing(browser: str, page: Path, width: int, height: int) -> list[str]:
    """The code blocks and tables of ``page`` that are wider than their box at ``width``."""
    probe = page.with_name(f".overflow-probe-{page.name}")
    probe.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    try:
        done = _run(
            browser,
            [f"--window-size={width},{height}", "--virtual-time-budget=4000", "--dump-dom",
             probe.as_uri()],
        )  # fmt: skip
    finally:
        probe.unlink(missing_ok=True)
    match = re.search(r'name="controlarm-overflow" content="(.*?)"', done.stdout)
    if not match:
        return ["(the probe did not run)"]
    import html
    import json

    return json.loads(html.unescape(match.group(1)))


def screenshot(
    browser: str, page: Path, out: Path, width: int, height: int, *, dark: bool = False
) -> None:
    _run(
        browser,
        [f"--window-size={width},{height}", "--virtual-time-budget=4000",
         f"--screenshot={out}", page.as_uri()],
        dark=dark,
    )  # fmt: skip


def page_height(browser: str, page: Path, width: int) -> int:
    """The page's full height at ``width``, px (for ``--full``)."""
    probe = page.with_name(f".height-probe-{page.name}")
    script = (
        "<script>window.addEventListener('load', function () {"
        "var m = document.createElement('meta'); m.name = 'controlarm-height';"
        "m.content = document.documentElement.scrollHeight; document.head.appendChild(m);"
        "});</script>"
    )
    probe.write_text(page.read_text().replace("</body>", script + "</body>"))
    try:
        done = _run(
            browser,
            [f"--window-size={width},900", "--virtual-time-budget=4000", "--dump-dom",
             probe.as_uri()],
        )  # fmt: skip
    finally:
        probe.unlink(missing_ok=True)
    match = re.search(r'name="controlarm-height" content="(\d+)"', done.stdout)
    return min(int(match.group(1)), 16000) if match else 900


def default_pages(html: Path) -> list[Path]:
    skip = ("genindex.html", "search.html")
    pages = sorted(p for p in html.glob("*.html") if p.name not in skip)
    pages += sorted((html / "auto_examples").glob("*.html"))
    pages += sorted((html / "notebooks").glob("*.html"))
    return [p for p in pages if p.name != "py-modindex.html"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pages", nargs="*", help="pages under --html (default: all)")
    parser.add_argument("--html", type=Path, default=ROOT / "docs" / "_build" / "html")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "_screenshots")
    parser.add_argument("--widths", type=int, nargs="+", default=[1280, 390])
    parser.add_argument("--height", type=int, default=900)
    parser.add_argument("--full", action="store_true", help="screenshots of the whole page")
    parser.add_argument("--no-dark", action="store_true", help="skip the dark-mode screenshots")
    args = parser.parse_args(argv)
    browser = chromium()
    if browser is None:
        print("chromium not found: apt-get install -y chromium", file=sys.stderr)
        return 2
    pages = [args.html / p for p in args.pages] if args.pages else default_pages(args.html)
    missing = [str(p) for p in pages if not p.is_file()]
    if missing:
        print(f"no such page: {', '.join(missing)} (build the docs first)", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    bad = 0
    for page in pages:
        name = page.relative_to(args.html).with_suffix("").as_posix().replace("/", "-")
        for k, width in enumerate(args.widths):
            height = page_height(browser, page, width) if args.full else args.height
            shot = args.out / f"{name}-{width}.png"
            screenshot(browser, page, shot, width, height)
            wide = overflowing(browser, page, width, args.height)
            print(f"{shot.relative_to(args.out.parent)}: {len(wide)} wide block(s)")
            for line in wide:
                print(f"    {line}")
            if k == 0:
                bad += bool(wide)
                if not args.no_dark:
                    screenshot(
                        browser, page, args.out / f"{name}-{width}-dark.png", width, height,
                        dark=True,
                    )  # fmt: skip
    print(f"{len(pages)} page(s); {bad} with wide code blocks at {args.widths[0]} px")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
