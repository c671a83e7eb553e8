"""A headless chromium page driven over the DevTools protocol (``--remote-debugging-pipe``).

The browser tests of the live view load the page once and keep it open: the view's later
scene updates reach it over viser's websocket, as they reach a user's browser, and each
screenshot waits for the scene it looks for (a capture is taken every ``poll_s`` until the
test's condition holds or ``timeout_s`` has passed) instead of a fixed virtual-time budget
in a fresh browser per screenshot, each of which started chromium, parsed the page's
JavaScript and compiled its shaders again (the two browser tests, browser processes
included, on the shared 2-core machine at load 7-12: 38.6-52.3 s of CPU and 111-139 s of wall
time with five browsers, 23.2-24.1 s and 56-67 s with one). Every read of the pipe has a
deadline, so a browser that stops answering fails the test instead of hanging it.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import signal
import time
from pathlib import Path

# chromium's own network traffic (sign-in, autofill queries, component and model updates)
# is turned off: the machine may have no network, and it only costs time here
FLAGS = (
    "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist", "--window-size=800,600", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-default-apps", "--disable-extensions", "--disable-breakpad",
    "--disable-client-side-phishing-detection", "--disable-domain-reliability",
    "--disable-features=AutofillServerCommunication,OptimizationHints,"
    "OptimizationGuideModelDownloading,Translate,MediaRouter",
)  # fmt: skip


def _pipe() -> tuple[int, int]:
    """A pipe whose two fds are 10 or above (never 3 or 4, which the browser's get)."""
    ends = []
    for fd in os.pipe():
        ends.append(fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10))
        os.close(fd)
    return ends[0], ends[1]


class BrowserError(RuntimeError):
    """The browser failed, answered with an error or did not answer in time."""


class HeadlessPage:
    """One chromium page at 800 x 600 px; :meth:`close` (or ``with``) ends the browser."""

    def __init__(self, chromium: str, profile: Path, timeout_s: float = 120.0):
        self._timeout = timeout_s
        to_browser, self._w = _pipe()  # the browser reads commands on its fd 3
        self._r, from_browser = _pipe()  # and writes answers and events on its fd 4
        # the pipe ends become the browser's fds 3 and 4 (posix_spawn: no Python runs in the
        # child, which a fork beside the view's threads must not do)
        cmd = [chromium, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-pipe",
               "about:blank"]  # fmt: skip
        null = (os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0)
        quiet = [(os.POSIX_SPAWN_OPEN, fd, os.devnull, os.O_WRONLY, 0) for fd in (1, 2)]
        self._pid = os.posix_spawn(chromium, cmd, os.environ, file_actions=[
            null, *quiet, (os.POSIX_SPAWN_DUP2, to_browser, 3),
            (os.POSIX_SPAWN_DUP2, from_browser, 4),
        ], setpgroup=0)  # fmt: skip
        self._status = None
        os.close(to_browser)
        os.close(from_browser)
        self._buf = b""
        self._id = 0
        self._session = None
        try:
            targets = self._send("Target.getTargets")["targetInfos"]
            page = next(t for t in targets if t["type"] == "page")
            self._session = self._send(
                "Target.attachToTarget", targetId=page["targetId"], flatten=True
            )["sessionId"]
            self._send("Page.enable")
            self._send(
                "Emulation.setDeviceMetricsOverride",
                width=800,
                height=600,
                deviceScaleFactor=1,
                mobile=False,
            )
        except BaseException:
            self.close()
            raise

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._r], [], [], left)[0]:
                raise BrowserError("chromium did not answer in time")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise BrowserError(f"chromium closed the pipe (status {self._poll()})")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def _send(self, method: str, *, timeout_s: float | None = None, **params) -> dict:
        """Send a command (to the page once attached; ``Browser.*`` to the browser) and
        return its result."""
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if self._session is not None and not method.startswith("Browser."):
            msg["sessionId"] = self._session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + (timeout_s or self._timeout)
        while True:
            answer = self._read(deadline)
            if answer.get("id") == self._id:
                if "error" in answer:
                    raise BrowserError(f"{method}: {answer['error']}")
                return answer.get("result", {})

    def open(self, url: str) -> None:
        """Load ``url`` and wait for its load event."""
        self._send("Page.navigate", url=url)
        deadline = time.monotonic() + self._timeout
        while True:
            event = self._read(deadline)
            if event.get("method") == "Page.loadEventFired":
                return

    def screenshot(self, out: Path, until=None, timeout_s: float = 120.0, poll_s: float = 0.25):
        """Capture the page into ``out`` (PNG), again every ``poll_s`` until ``until(out)``
        holds or ``timeout_s`` has passed (the last capture stays in ``out``: the test's own
        assertions judge it; on a loaded machine the first scene took up to 15 s)."""
        deadline = time.monotonic() + timeout_s
        while True:
            data = self._send("Page.captureScreenshot", format="png")["data"]
            out.write_bytes(base64.b64decode(data))
            if until is None or until(out) or time.monotonic() > deadline:
                return out
            time.sleep(poll_s)

    def _poll(self):
        """The browser's wait status once it has ended, else None."""
        if self._status is None:
            pid, status = os.waitpid(self._pid, os.WNOHANG)
            if pid:
                self._status = status
        return self._status

    def close(self) -> None:
        """End the browser (``Browser.close``; its process group killed if it has not ended
        within 30 s) and wait for it."""
        if self._poll() is None:
            try:
                self._send("Browser.close", timeout_s=30.0)
            except (BrowserError, OSError):
                pass
            deadline = time.monotonic() + 30.0
            while self._poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            if self._poll() is None:
                os.killpg(self._pid, signal.SIGKILL)  # the browser and its helpers
                self._status = os.waitpid(self._pid, 0)[1]
        for fd in (self._r, self._w):
            try:
                os.close(fd)
            except OSError:
                pass
