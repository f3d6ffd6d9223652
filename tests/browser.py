"""Headless Chromium (Debian's) driven over the DevTools protocol on a pipe, for the tests
that look at pages: load a page, wait for it, run JavaScript in it, take screenshots.

Why not `chromium --screenshot --virtual-time-budget`: on these machines, under load, a
WebGL page (the recording) now and then never reaches its virtual-time budget, and
Chromium hangs without a screenshot (seen in CI: three tries of 60 s each). Here every
step has a real-time limit, a page's own state (its animation's time) is asked for rather
than guessed from a budget, and a Chromium that stops answering is killed and started
again."""

import base64
import fcntl
import io
import json
import os
import select
import shutil
import subprocess
import tempfile
import time

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium")
# .ci/run installs Debian's chromium; on a machine without it the tests say so (in CI,
# where they must run, a missing browser fails them).
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and os.environ.get("CI") != "true",
    reason="Debian's chromium is not installed (apt-get install chromium; .ci/run does)",
)

# As the machine notes give them: without the background-networking flags, Chromium's
# connections are refused by the closed network, many at a time.
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--remote-debugging-pipe",
)


class BrowserTimeout(Exception):
    """Chromium did not answer within the step's time limit."""


class Chromium:
    """One headless Chromium with one page of `width` x `height` pixels. Commands go to
    its fd 3 and answers come from its fd 4, as JSON ended by a NUL byte."""

    def __init__(self, width: int, height: int, step_timeout: float = 60.0):
        assert CHROMIUM, "chromium is not installed"
        self.step_timeout = step_timeout
        self._profile = tempfile.TemporaryDirectory(ignore_cleanup_errors=True)
        to_browser, self._send_fd = os.pipe()
        self._recv_fd, from_browser = os.pipe()
        # bash gives Chromium the two pipe ends as fds 3 and 4, as the protocol wants; they
        # are moved above 9 first, so that neither already is 3 or 4.
        ends = [fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in (to_browser, from_browser)]
        os.close(to_browser)
        os.close(from_browser)
        to_browser, from_browser = ends
        script = f'exec "$0" "$@" 3<&{to_browser} 4>&{from_browser}'
        self._proc = subprocess.Popen(
            ["bash", "-c", script, CHROMIUM, *FLAGS, f"--user-data-dir={self._profile.name}"]
            + ["about:blank"],
            pass_fds=(to_browser, from_browser),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # its helper processes go with it when it is killed
        )
        os.close(to_browser)
        os.close(from_browser)
        self._buffer = b""
        self._next_id = 0
        self._events: list[dict] = []
        try:
            self._attach(width, height)
        except BaseException:
            self.close()
            raise

    def _attach(self, width: int, height: int) -> None:
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        attached = self.call("Target.attachToTarget", targetId=target, flatten=True)
        self._session = attached["sessionId"]
        self.call(
            "Emulation.setDeviceMetricsOverride",
            width=width,
            height=height,
            deviceScaleFactor=1,
            mobile=False,
            session=True,
        )
        self.call("Page.enable", session=True)
        self.call("Runtime.enable", session=True)  # reports each frame's JavaScript context

    def _read_message(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._recv_fd], [], [], left)[0]:
                raise BrowserTimeout("Chromium did not answer in time")
            chunk = os.read(self._recv_fd, 1 << 20)
            if not chunk:
                raise BrowserTimeout("Chromium closed its pipe")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method: str, session: bool = False, **params) -> dict:
        """Sends one command and returns its result; events that arrive meanwhile are kept."""
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params}
        if session:
            message["sessionId"] = self._session
        try:
            os.write(self._send_fd, json.dumps(message).encode() + b"\0")
        except BrokenPipeError:
            raise BrowserTimeout("Chromium closed its pipe") from None
        deadline = time.monotonic() + self.step_timeout
        while True:
            answer = self._read_message(deadline)
            if answer.get("id") == self._next_id:
                if "error" in answer:
                    raise RuntimeError(f"{method}: {answer['error']}")
                return answer["result"]
            self._events.append(answer)

    def wait_for_event(self, method: str) -> dict:
        deadline = time.monotonic() + self.step_timeout
        while True:
            for i, event in enumerate(self._events):
                if event.get("method") == method:
                    return self._events.pop(i)
            self._events.append(self._read_message(deadline))

    def open(self, page) -> None:
        """Loads the file `page` and waits for its load event."""
        self._events.clear()
        self.call("Page.navigate", url=page.as_uri(), session=True)
        self.wait_for_event("Page.loadEventFired")

    def frame_context(self, index: int = 0) -> int:
        """The JavaScript context of the page's `index`-th iframe (for `evaluate`)."""
        tree = self.call("Page.getFrameTree", session=True)["frameTree"]
        frame = tree["childFrames"][index]["frame"]["id"]
        # The contexts were reported as the page loaded (`open` kept those events); the
        # newest one of the frame that is not destroyed.
        destroyed = {
            e["params"]["executionContextId"]
            for e in self._events
            if e.get("method") == "Runtime.executionContextDestroyed"
        }
        for event in reversed(self._events):
            if event.get("method") == "Runtime.executionContextCreated":
                context = event["params"]["context"]
                aux = context.get("auxData", {})
                if aux.get("frameId") == frame and aux.get("isDefault"):
                    if context["id"] not in destroyed:
                        return context["id"]
        raise AssertionError(f"no JavaScript context for iframe {index}")

    def evaluate(self, expression: str, context: int | None = None):
        """The value of a JavaScript expression in the page, or in the frame of `context`
        (see `frame_context`); a Promise is awaited."""
        params = {"contextId": context} if context is not None else {}
        result = self.call(
            "Runtime.evaluate",
            expression=expression,
            awaitPromise=True,
            returnByValue=True,
            session=True,
            **params,
        )
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_until(self, expression: str, timeout: float, context: int | None = None) -> None:
        """Polls a JavaScript condition until it is true. The page answering but never
        meeting it fails the test (an AssertionError: no new Chromium would help)."""
        deadline = time.monotonic() + timeout
        while not self.evaluate(expression, context):
            assert time.monotonic() < deadline, f"the page never met {expression}"
            time.sleep(0.1)

    def screenshot(self, path) -> np.ndarray:
        """The page as drawn now, written to `path` (PNG) and returned as an RGB array in
        [0, 1]."""
        import matplotlib.image

        # Two animation frames first, so that what the page changed is drawn.
        self.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        data = base64.b64decode(
            self.call("Page.captureScreenshot", format="png", session=True)["data"]
        )
        path.write_bytes(data)
        return matplotlib.image.imread(io.BytesIO(data), format="png")[..., :3]

    def close(self) -> None:
        try:
            os.killpg(self._proc.pid, 9)
        except ProcessLookupError:
            pass
        self._proc.wait()
        os.close(self._send_fd)
        os.close(self._recv_fd)
        self._profile.cleanup()


def with_chromium(size: tuple[int, int], look, tries: int = 3):
    """`look(browser)` in a fresh Chromium of `size` (width, height) pixels; when Chromium
    stops answering, it is killed and `look` starts again in a new one."""
    for attempt in range(tries):
        browser = None
        try:
            browser = Chromium(*size)
            return look(browser)
        except BrowserTimeout:
            if attempt == tries - 1:
                raise
        finally:
            if browser is not None:
                browser.close()


def robot_pixels(image: np.ndarray) -> dict:
    """Masks of the head's orange and the tail's blue (model.py's colours, shaded)."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return {
        "orange": (r > 0.6) & (g > 0.25) & (g < 0.7) & (b < 0.25),
        "blue": (b > 0.5) & (r < 0.35) & (g < 0.6),
    }


# Meshcat's page keeps its viewer in `viewer`; the animation's time is its actions' time.
ANIMATION_LOADED = "typeof viewer !== 'undefined' && viewer.animator.duration > 0"
PLAYBACK_TIME = "viewer.animator.actions.reduce((t, a) => Math.max(t, a.time), 0)"


def recording_at(browser: Chromium, times_s, tmp_path, context: int | None = None) -> dict:
    """In an open Meshcat recording (the page, or the iframe of `context`): once its
    animation is loaded, whether it plays by itself and its duration (s); then, paused, a
    screenshot at each playback time (s), keyed by the time."""
    browser.wait_until(ANIMATION_LOADED, timeout=60, context=context)
    seen = {
        "playing": browser.evaluate("viewer.animator.playing", context),
        "duration": browser.evaluate("viewer.animator.duration", context),
    }
    browser.evaluate("viewer.animator.pause()", context)
    for t in times_s:
        browser.evaluate(f"viewer.animator.seek({t})", context)
        assert browser.evaluate(PLAYBACK_TIME, context) == pytest.approx(t)
        seen[t] = browser.screenshot(tmp_path / f"at_{t}s.png")
    return seen
