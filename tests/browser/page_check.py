"""The page at `/` in a real browser (Debian's chromium, driven by Playwright for Python).

Run by tests/formats_page.rs against a server it started:
    python page_check.py PAGE_URL AUDIO_FILE SCREENSHOT.png [TOKEN [SERVICE_URL]]

SERVICE_URL, when the page is served from another origin than the service (CORS), goes into the
page's service field.

Loads the page, sends AUDIO_FILE through the page's one file input and checks: no console error
and no page error, the figure drawn (a canvas that is not one flat colour), the pose changing
while the audio plays (two snapshots a second apart differ), the timeline drawn from the
Schedule. Writes a screenshot. Exit 0 when every check passes; the reason on stderr otherwise.
"""

import sys

from playwright.sync_api import sync_playwright

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    # Audio starts without a click (the file chooser is the user's gesture in a real browser).
    "--autoplay-policy=no-user-gesture-required",
]

# Pixels of the WebGL canvas, read back through a 2D canvas: how many differ from the corner
# (background) pixel, and a hash of all of them.
CANVAS_STATS = """() => {
  const c = document.querySelector('#view canvas');
  const o = document.createElement('canvas');
  o.width = c.width; o.height = c.height;
  const g = o.getContext('2d');
  g.drawImage(c, 0, 0);
  const d = g.getImageData(0, 0, o.width, o.height).data;
  let differing = 0, hash = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (d[i] !== d[0] || d[i + 1] !== d[1] || d[i + 2] !== d[2]) differing++;
    hash = (hash * 31 + d[i] * 7 + d[i + 1] * 3 + d[i + 2]) | 0;
  }
  return {differing, hash, pixels: d.length / 4};
}"""


def fail(message):
    print(f"page check failed: {message}", file=sys.stderr)
    sys.exit(1)


def main():
    base, audio, screenshot = sys.argv[1], sys.argv[2], sys.argv[3]
    token = sys.argv[4] if len(sys.argv) > 4 else ""
    service = sys.argv[5] if len(sys.argv) > 5 else ""
    problems = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1200, "height": 760})
        page.on("console", lambda m: m.type == "error" and problems.append(f"console: {m.text}"))
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        page.goto(base)
        page.wait_for_function("document.body.dataset.state === 'idle'", timeout=20_000)
        inputs = page.locator("input[type=file]")
        if inputs.count() != 1:
            fail(f"{inputs.count()} file inputs; the page has exactly one")
        if token or service:
            page.locator("details summary").click()
        if token:
            page.fill("#token", token)
        if service:
            page.fill("#base", service)
        inputs.set_input_files(audio)
        page.wait_for_function(
            "['ready', 'error'].includes(document.body.dataset.state)", timeout=60_000
        )
        if page.evaluate("document.body.dataset.state") != "ready":
            fail(f"the request failed: {page.text_content('#status')}")
        status = page.text_content("#status")
        if " gestures over " not in status or status.startswith("0 gestures"):
            fail(f"no gestures: {status}")
        # Audio time moves on, and the pose with it.
        page.wait_for_function("document.getElementById('audio').currentTime > 0.5", timeout=20_000)
        first = page.evaluate(CANVAS_STATS)
        t1 = page.evaluate("document.getElementById('audio').currentTime")
        page.wait_for_timeout(1200)
        second = page.evaluate(CANVAS_STATS)
        t2 = page.evaluate("document.getElementById('audio').currentTime")
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=screenshot, full_page=True)
        timeline = page.evaluate(
            """() => { const c = document.getElementById('timeline');
                       const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                       let ink = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) ink++;
                       return ink; }"""
        )
        browser.close()
    if problems:
        fail("; ".join(problems))
    if first["differing"] < first["pixels"] // 200:
        fail(f"the canvas is blank: {first['differing']} of {first['pixels']} pixels drawn")
    if not t2 > t1:
        fail(f"the audio does not advance ({t1} → {t2} s)")
    if first["hash"] == second["hash"]:
        fail(f"the pose did not change between {t1:.2f} s and {t2:.2f} s")
    if timeline == 0:
        fail("the timeline is empty")
    print(
        f"ok: {first['differing']} of {first['pixels']} pixels drawn, pose changed between "
        f"{t1:.2f} s and {t2:.2f} s, timeline drawn, screenshot {screenshot}"
    )


if __name__ == "__main__":
    main()
