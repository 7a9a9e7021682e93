"""Helpers for the designer's browser tests: read the DOM read-outs, map s-plane to pixels."""

from __future__ import annotations

import time
from typing import Any

# data coordinates of the named Bokeh figure -> page pixels
_TO_PAGE = """([name, x, y]) => {
  const m = Bokeh.documents[0].get_model_by_name(name);
  for (const r of Bokeh.index.roots) {
    const v = r.owner.find_one(m);
    if (v) {
      const rect = v.canvas_view.el.getBoundingClientRect();
      return [rect.left + v.frame.x_scale.compute(x), rect.top + v.frame.y_scale.compute(y)];
    }
  }
  return null;
}"""


def open_designer(context: Any, url: str) -> Any:
    page = context.new_page()
    page.goto(url)
    page.wait_for_selector("#designer-status", timeout=60000)
    return page


def revision(page: Any) -> int:
    return int(page.locator("#designer-status").get_attribute("data-revision"))


def wait_revision(page: Any, after: int, timeout_ms: int = 15000) -> int:
    """Wait until the page shows a state newer than revision ``after``; return the new one."""
    t_end = time.monotonic() + timeout_ms / 1000
    while time.monotonic() < t_end:
        r = revision(page)
        if r > after:
            return r
        page.wait_for_timeout(50)
    raise AssertionError(f"page did not update past revision {after}")


def wait_attr_change(
    page: Any, selector: str, name: str, old: float, timeout_ms: int = 15000
) -> float:
    """Wait until attribute ``name`` of ``selector`` differs from ``old``; return it."""
    t_end = time.monotonic() + timeout_ms / 1000
    while time.monotonic() < t_end:
        value = page.locator(selector).first.get_attribute(name)
        if value is not None and float(value) != old:
            return float(value)
        page.wait_for_timeout(50)
    raise AssertionError(f"{selector}[{name}] stayed at {old}")


def wait_no_error(page: Any, timeout_ms: int = 15000) -> None:
    """Wait until the page shows no error message."""
    t_end = time.monotonic() + timeout_ms / 1000
    while time.monotonic() < t_end:
        if error_text(page) == "":
            return
        page.wait_for_timeout(50)
    raise AssertionError(f"error still shown: {error_text(page)!r}")


def wait_gain(page: Any, expected: float, timeout_ms: int = 20000) -> None:
    """Wait until the displayed gain is ``expected`` (relative 1e-9)."""
    t_end = time.monotonic() + timeout_ms / 1000
    while time.monotonic() < t_end:
        if abs(gain(page) - expected) <= 1e-9 * abs(expected):
            return
        page.wait_for_timeout(100)
    raise AssertionError(f"gain stayed at {gain(page)}, expected {expected}")


def wait_error(page: Any, contains: str = "", timeout_ms: int = 15000) -> str:
    """Wait until the page shows an error message (containing ``contains``); return it."""
    t_end = time.monotonic() + timeout_ms / 1000
    while time.monotonic() < t_end:
        loc = page.locator("#designer-error.designer-error")
        if loc.count() and contains in str(loc.first.inner_text()):
            return str(loc.first.inner_text())
        page.wait_for_timeout(50)
    raise AssertionError(f"no error containing {contains!r}; shown: {error_text(page)!r}")


def gain(page: Any) -> float:
    return float(page.locator("#designer-status").get_attribute("data-gain"))


def displayed_poles(page: Any) -> list[complex]:
    rows = page.locator("tr.cl-pole")
    out = []
    for i in range(rows.count()):
        r = rows.nth(i)
        out.append(complex(float(r.get_attribute("data-re")), float(r.get_attribute("data-im"))))
    return out


def attr(page: Any, selector: str, name: str) -> float:
    return float(page.locator(selector).first.get_attribute(name))


def error_text(page: Any) -> str:
    loc = page.locator("#designer-error")
    return str(loc.inner_text()) if loc.count() else ""


def to_page(page: Any, figure: str, s: complex) -> tuple[float, float]:
    xy = page.evaluate(_TO_PAGE, [figure, s.real, s.imag])
    assert xy is not None, f"no Bokeh view for figure {figure!r}"
    return float(xy[0]), float(xy[1])


def set_text(page: Any, css_class: str, text: str) -> None:
    box = page.locator(f".{css_class} input").first
    box.fill(text)
    box.press("Enter")


def click_button(page: Any, css_class: str) -> None:
    page.locator(f".{css_class} button").first.click()
