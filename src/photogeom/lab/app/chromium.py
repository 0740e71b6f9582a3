"""How the lab is driven in headless Chromium (browser tests and benchmarks/lab.py).

Debian's chromium, never a browser downloaded by Playwright; the flags keep it from
reaching out to the network, which this machine's closed network would refuse anyway.
"""

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)
