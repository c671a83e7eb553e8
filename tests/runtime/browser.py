"""One headless chromium for the live view's browser tests, driven over the DevTools protocol
(``--remote-debugging-port``: JSON over a websocket). The page stays open while a test changes
the scene; before each screenshot the page runs for a budget of virtual time (as chromium's
``--virtual-time-budget`` does for a fresh page: timers and animations as fast as the machine
allows, so a loaded machine delays the shot but does not change it).

A fresh chromium per screenshot, as before, paid the browser's start, the page's load and an
8 s virtual-time budget of software (SwiftShader) rendering for every shot; here a shot after
the first one waits only until the scene shows the change it was taken for (``ready``), with
budgets from 0.5 s of virtual time up to the first shot's."""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import subprocess
import time
import urllib.request
from pathlib import Path

#: The virtual-time budgets of a shot [ms]: the next one only while ``ready`` is false.
FIRST_BUDGETS_MS = (8000, 16000, 30000)  # the page's load, its websocket and fade-in
CHANGE_BUDGETS_MS = (500, 2000, 8000, 16000, 30000)  # a scene change on the open page
TIMEOUT_S = 300.0  # s: one DevTools answer at most (a loaded 2-core machine)


class Browser:
    """A headless chromium with one page, 800 x 600 pixels, WebGL in software (SwiftShader).

    ``open(url)`` loads a page; ``screenshot(out, ready, budgets_ms)`` saves a PNG of it."""

    def __init__(self, chromium: str, folder: Path) -> None:
        from websockets.sync.client import connect

        profile = Path(folder) / "profile"
        cmd = [
            chromium, "--headless", "--no-sandbox", "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--window-size=800,600",
            "--no-first-run", "--no-default-browser-check", f"--user-data-dir={profile}",
            "--remote-debugging-port=0", "about:blank",
        ]  # fmt: skip
        self._log = open(Path(folder) / "chromium.log", "w")  # noqa: SIM115 (closed in close)
        # its own session: close() ends chromium and the processes it started
        self._proc = subprocess.Popen(cmd, stdout=self._log, stderr=self._log,
                                      start_new_session=True)  # fmt: skip
        self._id = 0
        self._events: list[str] = []
        self._ws = None
        try:
            port = self._devtools_port(profile / "DevToolsActivePort")
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list",
                                        timeout=TIMEOUT_S) as r:  # fmt: skip
                page = next(p for p in json.load(r) if p.get("type") == "page")
            self._ws = connect(page["webSocketDebuggerUrl"], max_size=None,
                               open_timeout=TIMEOUT_S)  # fmt: skip
            self._call("Page.enable")
            # the page's own size, as ``--screenshot --window-size=800,600`` draws it
            self._call("Emulation.setDeviceMetricsOverride", width=800, height=600,
                       deviceScaleFactor=1, mobile=False)  # fmt: skip
        except BaseException:
            self.close()
            raise

    def _devtools_port(self, path: Path) -> int:
        """The port chromium writes to ``DevToolsActivePort`` in its profile once it listens."""
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                break
            try:
                first = path.read_text().split("\n", 1)[0]
                if first.strip():
                    return int(first)
            except (OSError, ValueError):
                pass
            time.sleep(0.05)
        self._log.flush()
        text = (Path(self._log.name)).read_text()[-3000:]
        raise RuntimeError(f"chromium opened no DevTools port (exit {self._proc.poll()}):\n{text}")

    def _recv(self, timeout_s: float) -> dict:
        msg = json.loads(self._ws.recv(timeout=timeout_s))
        if "id" not in msg:
            self._events.append(msg.get("method", ""))
        return msg

    def _call(self, method: str, **params) -> dict:
        """One DevTools command's result (the events that arrive meanwhile are kept)."""
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = self._recv(TIMEOUT_S)
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def _wait_event(self, method: str) -> None:
        deadline = time.monotonic() + TIMEOUT_S
        while method not in self._events:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {method} within {TIMEOUT_S} s")
            self._recv(left)

    def open(self, url: str) -> None:
        """Navigate the page to ``url`` with its virtual time paused: the page loads in the
        next screenshot's budget, as chromium's ``--virtual-time-budget`` loads a fresh one."""
        self._call("Emulation.setVirtualTimePolicy", policy="pause")
        self._call("Page.navigate", url=url)

    def screenshot(self, out: Path, ready=None, budgets_ms=FIRST_BUDGETS_MS) -> Path:
        """Let the page run each budget of virtual time in turn and save it as a PNG to
        ``out`` after each, until ``ready(out)`` is true (after the first budget when
        ``ready`` is None); returns ``out``: the last shot taken, ready or not."""
        for budget_ms in budgets_ms:
            self._events.clear()
            self._call("Emulation.setVirtualTimePolicy", policy="pauseIfNetworkFetchesPending",
                       budget=budget_ms)  # fmt: skip
            self._wait_event("Emulation.virtualTimeBudgetExpired")
            png = self._call("Page.captureScreenshot", format="png")["data"]
            Path(out).write_bytes(base64.b64decode(png))
            if ready is None or ready(out):
                break
        return out

    def close(self) -> None:
        if self._ws is not None:
            self._ws.close()
            self._ws = None
        # chromium and what it started (its own process group) end; its pid is not reaped
        # (so not reused) until the group's last signal has been sent
        group = self._proc.pid
        if self._proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(group, signal.SIGTERM)
            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline:
                info = os.waitid(os.P_PID, group, os.WEXITED | os.WNOHANG | os.WNOWAIT)
                if info is not None:
                    break
                time.sleep(0.05)
            with contextlib.suppress(ProcessLookupError):
                os.killpg(group, signal.SIGKILL)
            self._proc.wait()
        self._log.close()
