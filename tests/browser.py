"""Debian's headless Chromium, driven by selenium (`make test` installs both), for the
pages the project writes."""
import contextlib
import shutil

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
# As root, in a machine with no network: no sandbox, and nothing that calls home (its
# refused connections would fill the log).
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1280,2400")


@contextlib.contextmanager
def chromium():
    """A browser whose console messages `get_log("browser")` returns."""
    if not (shutil.which(CHROMIUM) and shutil.which(DRIVER)):
        raise RuntimeError("no Chromium: `make test` installs it (Debian's chromium and chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in FLAGS:
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    browser = webdriver.Chrome(service=Service(DRIVER), options=options)
    try:
        yield browser
    finally:
        browser.quit()


def images(browser) -> list[tuple[str, bool]]:
    """Each image of the page: its src and whether it loaded."""
    return [tuple(pair) for pair in browser.execute_script(
        "return Array.from(document.images, i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0])")]
