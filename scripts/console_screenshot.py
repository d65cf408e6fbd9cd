"""Screenshot of the operator console in headless Chromium (the picture in docs/operations.md).

    python scripts/console_screenshot.py --url http://127.0.0.1:8000 --key $OPERATOR_KEY --zone z-d \
        --days 7 --preview temperature_setpoint=24 --out docs/img/console.png

Signs in, opens the zone, optionally fills and previews an SLA (nothing is posted), and saves a full-page
PNG. Uses Debian's chromium (scripts/install_chromium.sh) through playwright, like the console test.
"""

from __future__ import annotations

import argparse
import shutil

from playwright.sync_api import sync_playwright


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--url", default="http://127.0.0.1:8000")
    ap.add_argument("--key", required=True, help="an API key (operator to show the preview)")
    ap.add_argument("--zone", required=True)
    ap.add_argument("--days", default="3", choices=["1", "3", "7", "14"])
    ap.add_argument(
        "--preview", action="append", default=[], metavar="NAME=VALUE", help="psi value to preview"
    )
    ap.add_argument("--reason", default="", help="text typed into the reason field")
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--out", default="console.png")
    args = ap.parse_args()
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": args.width, "height": 900}, device_scale_factor=1)
        page.goto(args.url.rstrip("/") + "/console")
        page.fill("#key", args.key)
        page.click("#signin-form button")
        row = page.locator(f"#zones tr[data-zone='{args.zone}']")
        row.wait_for()
        row.click()
        page.wait_for_selector("#chart svg")
        if args.days != "3":
            page.select_option("#days", args.days)
            page.wait_for_timeout(300)
            page.wait_for_selector("#chart svg")
        for item in args.preview:
            name, _, value = item.partition("=")
            page.fill(f"#psi-fields input[name='{name}']", value)
        if args.preview:
            page.click("#preview-btn")
            page.wait_for_selector("#preview:not([hidden])")
        if args.reason:
            page.fill("#reason", args.reason)
        page.wait_for_timeout(300)
        page.screenshot(path=args.out, full_page=True)
        browser.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
