"""The bite-choice page end to end: the whole graph in the simulator with feeding-web-ui,
driven in headless Chromium (Debian's chromium, through Playwright) on a phone-sized
screen. The person taps an item, the arm acquires it, the page shows progress and the
outcome; the person says the force check was wrong, and their verdict reaches
/feeding/acquisition/trials (read by a Cyclone DDS peer) as the same trial decided by the
person; then skip and done. A second browser that sends a goal at the same moment is told
it lost; requests without the token get 401; every percentage stays on one line on the
phone-sized screen.

Screenshots go to $FEEDING_SCREENSHOTS (a directory) when it is set.
"""

import os
import re
import secrets
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from conftest import NAMES, REPO_ROOT, start_sim_graph, wait_until
from mujoco_bridge import ros2_types as rt

SCENE = REPO_ROOT / "config" / "scenes" / "ci_plate.yaml"
CHROMIUM = "/usr/bin/chromium"
# As the workplace's machines need them: no background connections to the closed network.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
PHONE = {"viewport": {"width": 390, "height": 844}, "device_scale_factor": 2, "is_mobile": True, "has_touch": True}


def shot(page, name):
    out = os.environ.get("FEEDING_SCREENSHOTS")
    if out:
        Path(out).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(out) / f"{name}.png"), full_page=True)


def status_of(url):
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


def test_the_person_taps_an_item_and_the_arm_acquires_it(launch, bin_path, tmp_path, participant):
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: scripts/setup.sh installs Debian's chromium")
    from playwright.sync_api import sync_playwright

    bin_path("feeding-web-ui")
    token = "t" + secrets.token_hex(12)
    params = tmp_path / "web_ui.yaml"
    params.write_text(f"web_ui:\n  ros__parameters:\n    port: 0\n    bind: 127.0.0.1\n    token: {token}\n"
                      "    image_rate_hz: 4.0\n")
    trials = rt.reader(participant, "feeding_msgs/msg/AcquisitionTrial", NAMES["trials"],
                       rt.qos(depth=50))
    graph = start_sim_graph(launch, SCENE, "--outcome-seed 3", ros_args=["--params-file", str(params)])
    wait_until(lambda: re.search(r"page on http://127\.0\.0\.1:(\d+)/", graph.stderr()), timeout=30,
               what="the page's URL in the log")
    port = int(re.search(r"page on http://127\.0\.0\.1:(\d+)/", graph.stderr()).group(1))
    base = f"http://127.0.0.1:{port}"
    assert token not in graph.stderr(), "a token given as a parameter is never logged"
    assert status_of(f"{base}/") == 401
    assert status_of(f"{base}/?token=wrong") == 401
    assert status_of(f"{base}/plate.jpg") == 401
    assert status_of(f"{base}/?token={token}") == 200

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            ctx_a, ctx_b = browser.new_context(**PHONE), browser.new_context(**PHONE)
            a, b = ctx_a.new_page(), ctx_b.new_page()
            for p in (a, b):
                p.goto(f"{base}/?token={token}")
            for p in (a, b):
                p.wait_for_selector("#items .item", timeout=120_000)
                p.wait_for_function("document.getElementById('plate').naturalWidth > 0", timeout=60_000)
            items = a.locator("#items .item")
            first = items.first.inner_text()
            print("first item button:", first.replace("\n", " "))
            assert "%" in first and "skewer" in first, first
            # Each figure on one line: the rate's box is one line high, never "99" over "%".
            rates = a.evaluate("""[...document.querySelectorAll('#items .item .rate')].map(e => {
                const r = e.getBoundingClientRect();
                return [e.textContent, r.height, parseFloat(getComputedStyle(e).lineHeight) ||
                        1.3 * parseFloat(getComputedStyle(e).fontSize)]; })""")
            assert rates and all(h < 1.5 * line for _, h, line in rates), rates
            shot(a, "1_plate")

            # Two screens send a goal at the same moment: exactly one is accepted, the other is told.
            ids = [items.nth(k).get_attribute("data-id") for k in range(min(2, items.count()))]
            target = ids[0]
            other = ids[-1]
            a.evaluate(f"acquire({target!r})")
            b.evaluate(f"acquire({other!r})")
            wait_until(lambda: a.locator("#progress").is_visible(), timeout=20, what="progress on screen A")
            wait_until(lambda: b.locator("#message").is_visible(), timeout=20, what="the refusal on screen B")
            told = b.locator("#message").inner_text()
            print("screen B was told:", told)
            assert "another screen" in told, told
            assert a.locator("#message").is_hidden()
            assert b.locator("#progress").is_visible(), "screen B shows the running goal too"
            assert b.locator("#items .item").first.is_disabled()

            phases = set()
            deadline = time.monotonic() + 240
            while time.monotonic() < deadline and not a.locator("#outcome").is_visible():
                if a.locator("#progress").is_visible():
                    phases.add(a.locator("#progress").inner_text())
                    if len(phases) == 3:
                        shot(a, "2_progress")
                time.sleep(0.1)
            outcome = a.locator("#outcome").inner_text()
            print("progress seen:", sorted(phases))
            print("outcome:", outcome)
            assert a.locator("#outcome").is_visible(), "no outcome within 240 s"
            assert any("skewering" in p for p in phases), phases
            assert f"Item {target}" in outcome, outcome
            assert re.search(r"acquired|missed", outcome), outcome
            assert re.search(r"\((VS|TV|TA)(0|90), predicted \d+\xa0%\)", outcome), outcome  # a figure never wraps from its unit
            for button in ("#retry", "#skip", "#done", "#on-fork", "#missed"):
                assert a.locator(button).is_visible(), button
            assert "decided by the force check" in outcome, outcome
            shot(a, "3_outcome")

            # The person says the force check was wrong.
            force_said_on_fork = "acquired" in outcome
            seen = []

            def trials_came(n):
                seen.extend(rt.take_all(trials))
                return len(seen) >= n

            wait_until(lambda: trials_came(1), timeout=20, what="arm control's trial of the try")
            a.locator("#missed" if force_said_on_fork else "#on-fork").click()
            wait_until(lambda: "decided by the person" in a.locator("#outcome").inner_text(), timeout=20,
                       what="the outcome as the person said it")
            judged = a.locator("#outcome").inner_text()
            print("after the verdict:", judged)
            assert ("missed" if force_said_on_fork else "acquired") in judged, judged
            assert "decided by the person" in b.locator("#outcome").inner_text(), "both screens show it"
            wait_until(lambda: trials_came(2), timeout=20, what="the person's verdict on /feeding/acquisition/trials")
            force, person = seen[0], seen[1]
            print("trials:", force, person)
            assert force.decided_by == 0, "DECIDED_BY_FORCE_CHECK"
            assert force.item_id == target and force.success is force_said_on_fork
            assert person.decided_by == 1 and person.success is (not force_said_on_fork)
            assert (person.stamp.sec, person.stamp.nanosec, person.item_id, person.action) == (
                force.stamp.sec, force.stamp.nanosec, force.item_id, force.action), "the same trial, judged"
            shot(a, "3b_verdict")

            # Skip that item: it is marked on both screens; done ends the session.
            a.locator("#skip").click()
            # Missed: the item is still there and marked skipped on both screens; acquired: it
            # has left the plate, and skipping it is refused with the reason.
            wait_until(lambda: b.locator(f'#items .item.skipped[data-id="{target}"]').count() == 1
                       or (a.locator(f'#items .item[data-id="{target}"]').count() == 0
                           and "not on the plate" in a.locator("#message").inner_text()),
                       timeout=20, what="the skip on screen B")
            a.locator("#done").click()
            wait_until(lambda: "Enjoy your meal" in a.locator("#outcome").inner_text(), timeout=20,
                       what="the done screen")
            assert a.locator("#robot-choose").is_disabled() and a.locator("#newplate").is_visible()
            shot(a, "4_done")
            # After done, a goal from the other screen is refused too.
            b.evaluate("acquire('')")
            wait_until(lambda: "done" in b.locator("#message").inner_text(), timeout=20, what="refusal after done")
        finally:
            browser.close()
    assert graph.running(), graph.describe()
    log = graph.stderr()
    assert "web: screen 1 connected" in log and "refused: another screen" in log
