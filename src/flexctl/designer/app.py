"""The Panel/Bokeh page of the designer: one :class:`DesignerApp` per browser session.

The page is a thin layer: every widget event becomes an edit (:mod:`flexctl.designer.state`),
:func:`~flexctl.designer.state.update` gives the new state, :func:`compute_views` the new views,
and :meth:`DesignerApp.refresh` copies them into the Bokeh data sources and the HTML read-outs.

Values the browser tests read are rendered into DOM elements with stable ids / classes:
``#designer-status`` (``data-revision``, ``data-gain``, ``data-stable``), ``#pole-table`` rows
``tr.cl-pole`` (``data-re``, ``data-im``, ``data-zeta``, ``data-wn``), ``#pick-readout``,
``#designer-error``, ``#comp-roots`` items ``li.comp-zero`` / ``li.comp-pole`` and
``#view-signature`` (``data-locus``, ``data-step``).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import html
import io
import logging
import math
import queue
import threading
from typing import Any

import numpy as np
import panel as pn
from bokeh.events import Tap
from bokeh.models import ColumnDataSource, PointDrawTool, Range1d
from bokeh.models.annotations import BoxAnnotation, Span
from bokeh.plotting import figure

from flexctl.designer import design_file
from flexctl.designer.figures import render_figure
from flexctl.designer.plant import LoopSpec, build_plant
from flexctl.designer.robust import robustness_parameters
from flexctl.designer.state import (
    AddRoot,
    DesignState,
    Edit,
    MoveRoot,
    PickLocus,
    RemoveRoot,
    SetBalloonGains,
    SetGain,
    SetLoop,
    SetPlantParam,
    SetRequirements,
    SetRobustness,
    initial_state,
    update,
)
from flexctl.designer.views import ViewData, compute_overlay, compute_views
from flexctl.errors import FlexctlError

__all__ = ["DesignerApp", "push_views", "make_sources"]

_OFF = "(off)"
_log = logging.getLogger(__name__)


def _fmt(x: float) -> str:
    return f"{x:.6g}" if math.isfinite(x) else str(x)


def _complex_text(z: complex) -> str:
    if z.imag == 0:
        return f"{z.real:.5g}"
    sign = "+" if z.imag >= 0 else "-"
    return f"{z.real:.5g}{sign}{abs(z.imag):.5g}j"


def make_sources() -> dict[str, ColumnDataSource]:
    """The Bokeh data sources the page draws from (empty)."""
    names = {
        "branches": ("xs", "ys"),
        "robust": ("xs", "ys"),
        "regions": ("xs", "ys"),
        "plant_poles": ("x", "y"),
        "plant_zeros": ("x", "y"),
        "comp_zeros": ("x", "y"),
        "comp_poles": ("x", "y"),
        "comp_zeros_conj": ("x", "y"),
        "comp_poles_conj": ("x", "y"),
        "cl_poles": ("x", "y"),
        "pick": ("x", "y"),
        "step": ("t", "y"),
        "bode": ("w", "out_mag", "err_mag", "out_phase", "err_phase"),
    }
    return {k: ColumnDataSource({c: [] for c in cols}) for k, cols in names.items()}


def _upper(roots: np.ndarray) -> np.ndarray:
    return roots[roots.imag >= 0]


def _set_if_changed(source: ColumnDataSource, data: dict[str, Any]) -> None:
    """Assign ``data`` unless the source already holds it.

    The draggable sources are edited by the browser's draw tool; echoing the same positions
    back in the middle of a drag would reset the tool's increments.
    """
    cur = source.data
    if all(
        k in cur and len(cur[k]) == len(v) and np.allclose(np.asarray(cur[k], float), v,
                                                           rtol=1e-12, atol=0.0)
        for k, v in data.items()
    ):
        return
    source.data = data


def push_views(sources: dict[str, ColumnDataSource], v: ViewData, draggable: bool = True) -> None:
    """Copy ``v`` into the data sources (what a browser update costs on the server side).

    ``draggable=False`` leaves the two sources the draw tool edits alone (while newer drag
    positions are still being computed, the browser's are the current ones).
    """
    sources["branches"].data = {
        "xs": [b[0] for b in v.branches],
        "ys": [b[1] for b in v.branches],
    }
    sources["robust"].data = {
        "xs": [b[0] for b in v.robust_branches],
        "ys": [b[1] for b in v.robust_branches],
    }
    xs: list[Any] = []
    ys: list[Any] = []
    for region in v.regions:
        xs.extend(list(p) for p in region.xs)
        ys.extend(list(p) for p in region.ys)
    sources["regions"].data = {"xs": xs, "ys": ys}
    for key, roots in (("plant_poles", v.plant_poles), ("plant_zeros", v.plant_zeros)):
        sources[key].data = {"x": roots.real, "y": roots.imag}
    for key, roots in (("comp_zeros", v.comp_zeros), ("comp_poles", v.comp_poles)):
        up = _upper(roots)
        low = roots[roots.imag < 0]
        if draggable:
            _set_if_changed(sources[key], {"x": list(up.real), "y": list(up.imag)})
        sources[key + "_conj"].data = {"x": low.real, "y": low.imag}
    sources["cl_poles"].data = {"x": v.closed_loop_poles.real, "y": v.closed_loop_poles.imag}
    if v.pick is not None:
        sources["pick"].data = {"x": [v.pick.s.real], "y": [v.pick.s.imag]}
    else:
        sources["pick"].data = {"x": [], "y": []}
    sources["step"].data = {"t": v.t, "y": v.step}
    sources["bode"].data = {
        "w": v.w,
        "out_mag": v.out_mag_db,
        "err_mag": v.err_mag_db,
        "out_phase": v.out_phase_deg,
        "err_phase": v.err_phase_deg,
    }


def _pole_table(v: ViewData) -> str:
    rows = []
    for r in v.rows:
        cls = "cl-pole violation" if r.violations else "cl-pole"
        rows.append(
            f'<tr class="{cls}" data-re="{r.s.real!r}" data-im="{r.s.imag!r}" '
            f'data-zeta="{r.zeta!r}" data-wn="{r.wn!r}">'
            f"<td>{html.escape(_complex_text(r.s))}</td><td>{r.zeta:.4f}</td>"
            f"<td>{r.wn:.5g}</td><td>{html.escape(', '.join(r.violations))}</td></tr>"
        )
    return (
        '<table id="pole-table" style="font-size:12px;border-collapse:collapse">'
        "<tr><th>closed-loop pole [rad/s]</th><th>zeta</th><th>wn [rad/s]</th>"
        "<th>violates</th></tr>" + "".join(rows) + "</table>"
    )


def _status(v: ViewData, state: DesignState) -> str:
    m = v.margins
    parts = [
        f'<div id="designer-status" data-revision="{state.revision}" data-gain="{v.gain!r}" '
        f'data-stable="{str(v.stable).lower()}">',
        f"<b>K</b> = {v.gain:.6g} &nbsp; <b>{'stable' if v.stable else 'UNSTABLE'}</b><br>",
        f"GM {_fmt(m.gain_margin_db)} dB, PM {_fmt(m.phase_margin_deg)} deg<br>",
    ]
    if v.balloon_gains is not None:
        k1, k2, k3 = v.balloon_gains
        parts.append(
            f'<span id="balloon-gains" data-k1="{k1!r}" data-k2="{k2!r}" data-k3="{k3!r}">'
            f"K1 = {k1:.5g}, K2 = {k2:.5g}, K3 = {k3:.5g}</span><br>"
        )
    if v.violations:
        parts.append(
            '<span id="violations" style="color:#b00">requirements violated: '
            + html.escape(", ".join(v.violations))
            + "</span><br>"
        )
    else:
        parts.append('<span id="violations" data-none="true">requirements met</span><br>')
    if v.robust is not None:
        rb = v.robust
        parts.append(
            f'<span id="robust-summary" data-worst-zeta="{rb.worst_damping!r}" '
            f'data-worst-factor="{rb.worst_factor!r}">robustness ({html.escape(rb.parameter)} '
            f"x{rb.factors[0]:.3g}..{rb.factors[-1]:.3g}): worst zeta {rb.worst_damping:.4f} "
            f"at x{rb.worst_factor:.3g}; {'all stable' if rb.all_stable else 'NOT all stable'}"
            "</span><br>"
        )
    if v.pick is not None:
        p = v.pick
        parts.append(
            f'<span id="pick-readout" data-s-re="{p.s.real!r}" data-s-im="{p.s.imag!r}" '
            f'data-gain="{p.gain!r}" data-zeta="{p.zeta!r}" data-wn="{p.wn!r}">'
            f"picked s = {html.escape(_complex_text(p.s))}: K = {p.gain:.6g}, "
            f"zeta = {p.zeta:.4f}, wn = {p.wn:.5g} rad/s</span><br>"
        )
    locus_sig = float(sum(np.sum(np.abs(x + 1j * y)) for x, y in v.branches))
    step_sig = float(np.sum(np.abs(v.step)))
    parts.append(
        f'<span id="view-signature" data-locus="{locus_sig!r}" data-step="{step_sig!r}" '
        'style="display:none"></span></div>'
    )
    return "".join(parts)


def _comp_list(state: DesignState) -> str:
    items = []
    for kind, roots in (("zero", state.zeros), ("pole", state.poles)):
        for i, z in enumerate(roots):
            pair = " (pair)" if z.imag else ""
            items.append(
                f'<li class="comp-{kind}" data-index="{i}" data-re="{z.real!r}" '
                f'data-im="{z.imag!r}">{kind} {i}: {html.escape(_complex_text(z))}{pair}</li>'
            )
    return '<ul id="comp-roots" style="font-size:12px">' + "".join(items) + "</ul>"


_EXECUTOR: list[concurrent.futures.ThreadPoolExecutor] = []


def _overlay_executor() -> concurrent.futures.ThreadPoolExecutor:
    """One worker thread for the overlays of all sessions (stale requests return at once)."""
    if not _EXECUTOR:
        _EXECUTOR.append(
            concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="overlay")
        )
    return _EXECUTOR[0]


def _compute(old: DesignState, new: DesignState) -> tuple[DesignState, ViewData | None]:
    """The views of ``new`` (None for a refused edit: the old views stay valid).

    An unexpected exception is logged and becomes an "internal error" message on ``old``.
    """
    if new.error is not None and new.revision == old.revision:
        return new, None
    try:
        return new, compute_views(new, overlay=False)
    except Exception as exc:  # noqa: BLE001 - a bug must not take the session down
        _log.exception("designer: computing the views failed")
        msg = f"internal error ({type(exc).__name__}: {exc}); edit ignored"
        return dataclasses.replace(old, error=msg), None


class _EditWorker:
    """One thread per served session: applies the session's jobs in order, off the server's
    event loop, and installs each result on the next tick. Consecutive drag positions of the
    same root are collapsed to the latest."""

    def __init__(self, app: DesignerApp, doc: Any) -> None:
        self._app = app
        self._doc = doc
        self._state = app.state
        self._jobs: queue.Queue[Any] = queue.Queue()
        self._active = 0
        self._lock = threading.Lock()
        threading.Thread(target=self._run, name="designer-edits", daemon=True).start()
        try:
            pn.state.on_session_destroyed(lambda _ctx: self._jobs.put(None))
        except Exception:  # noqa: BLE001 - no session hook: the daemon thread idles
            _log.debug("designer: no session-destroyed hook")

    def submit(self, job: Any, key: Any) -> None:
        with self._lock:
            self._active += 1
        self._jobs.put((job, key))

    def busy(self) -> bool:
        with self._lock:
            return self._active > 0

    def _run(self) -> None:
        while True:
            item = self._jobs.get()
            if item is None:
                return
            batch = [item]
            while True:
                try:
                    nxt = self._jobs.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    return
                batch.append(nxt)
            kept = [b for i, b in enumerate(batch)
                    if b[1] is None or i + 1 == len(batch) or batch[i + 1][1] != b[1]]
            with self._lock:
                self._active -= len(batch) - len(kept)  # superseded drag positions
            for job, _key in kept:
                old = self._state
                try:
                    new, views = _compute(old, job(old))
                except Exception as exc:  # noqa: BLE001
                    _log.exception("designer: edit failed")
                    new, views = dataclasses.replace(old, error=f"internal error ({exc})"), None
                self._state = new
                with self._lock:
                    self._active -= 1
                    more = self._active > 0
                self._doc.add_next_tick_callback(self._installer(new, views, more))

    def _installer(self, new: DesignState, views: ViewData | None, more: bool) -> Any:
        def install() -> None:
            self._app._install(new, views, more)

        return install


def _loop_identity(loop: LoopSpec) -> tuple[Any, ...]:
    """The loop without its parameter overrides: a change here needs other widgets."""
    return (loop.kind, loop.expression, loop.axis, loop.form, loop.preset, loop.num, loop.den)


class DesignerApp:
    """The designer page for one browser session (its own state, sources and widgets).

    Parameters
    ----------
    loop : LoopSpec
        The loop to open.
    """

    def __init__(self, loop: LoopSpec) -> None:
        self._doc = pn.state.curdoc  # the session's document (None without a server)
        self.state = initial_state(loop)
        self.views: ViewData = compute_views(self.state, overlay=False)
        self.sources = make_sources()
        self._syncing = False
        self._slider_driven = False
        self._overlay_pending = False
        self._worker = _EditWorker(self, self._doc) if self._served() else None
        self._build()
        self.refresh(reset_ranges=True, views=self.views)

    def _served(self) -> bool:
        return self._doc is not None and self._doc.session_context is not None

    # ---- edits --------------------------------------------------------------------------
    def apply(self, edit: Edit) -> None:
        """Apply one edit and refresh the page (through the session's worker when served)."""
        key = ("move", edit.kind, edit.index) if isinstance(edit, MoveRoot) else None
        self._submit(lambda st: update(st, edit), key)

    def _submit(self, job: Any, key: Any = None) -> None:
        """Run ``job(state) -> state`` and install the result with its views.

        Served, the job and the view computation run in the session's worker thread (a long
        locus must not block the server for the other sessions) and the result is installed on
        the next tick; otherwise at once.
        """
        if self._worker is None:
            new, views = _compute(self.state, job(self.state))
            self._install(new, views, more_pending=False)
        else:
            self._worker.submit(job, key)

    def _install(self, new: DesignState, views: ViewData | None, more_pending: bool) -> None:
        """Make ``new`` the session's state and show it (``views`` None: keep the views)."""
        old = self.state
        self.state = new
        if views is None:
            self.refresh()
        elif _loop_identity(new.loop) != _loop_identity(old.loop):
            self.views = views
            self._build()  # other widgets (balloon gains, parameter sliders) for the new loop
            self.layout.objects = list(self._layout.objects)
            self.refresh(reset_ranges=True, views=views)
        else:
            self.refresh(reset_ranges=new.loop != old.loop, views=views,
                         keep_draggable=more_pending)

    def _set_state(self, new: DesignState) -> None:
        """Replace the whole state (e.g. an imported design)."""
        self._submit(lambda st: dataclasses.replace(new, revision=st.revision + 1))

    def _show_error(self, message: str) -> None:
        self._submit(lambda st: dataclasses.replace(st, error=message))

    def _later(self, fn: Any) -> None:
        """Run ``fn`` on the next tick of the session's event loop (it then holds the document
        lock, which Panel widget callbacks do not always have); at once without a server."""
        doc = self._doc
        if doc is not None and doc.session_context is not None:
            doc.add_next_tick_callback(fn)
        else:
            fn()

    def _edit(self, edit: Edit) -> None:
        """Apply an edit coming from a Panel widget (see :meth:`_later`)."""
        self._later(lambda: self.apply(edit))

    def refresh(
        self, reset_ranges: bool = False, views: ViewData | None = None,
        keep_draggable: bool = False,
    ) -> None:
        """Push the views of the current state (``views``, or recomputed when stale) into the
        page.

        The main views (locus, poles, step, Bode) go first; the robustness overlay follows from
        a worker thread (at once when there is no server).
        """
        if views is None and self.views.revision != self.state.revision:
            views = compute_views(self.state, overlay=False)
        if views is not None:
            self.views = views
            self._overlay_pending = self.state.robustness.parameter is not None
        self._push(reset_ranges, keep_draggable)
        if self._overlay_pending:
            self._start_overlay(self.state)

    def _start_overlay(self, state: DesignState) -> None:
        """Compute the robustness overlay of ``state``: in a worker thread when served (it can
        take seconds and must not block the server), at once otherwise."""
        doc = self._doc
        if doc is None or doc.session_context is None:
            self._apply_overlay(state.revision, *compute_overlay(state))
            return

        def work() -> None:
            if state.revision != self.state.revision:
                return  # stale: a newer edit queued its own overlay
            try:
                branches, summary = compute_overlay(state)
            except Exception:  # noqa: BLE001 - the page keeps its main views
                _log.exception("designer: robustness overlay failed")
                return
            doc.add_next_tick_callback(
                lambda: self._apply_overlay(state.revision, branches, summary)
            )

        _overlay_executor().submit(work)

    def _apply_overlay(self, revision: int, branches: Any, summary: Any) -> None:
        if revision != self.state.revision:
            return
        self.views = dataclasses.replace(self.views, robust_branches=branches, robust=summary)
        self._overlay_pending = False
        self._push(False)

    def _push(self, reset_ranges: bool, keep_draggable: bool = False) -> None:
        v = self.views
        self._syncing = True
        try:
            push_views(self.sources, v, draggable=not keep_draggable)
            if reset_ranges:
                x0, x1, y0, y1 = v.extent
                self.locus_fig.x_range.update(start=x0, end=x1)
                self.locus_fig.y_range.update(start=y0, end=y1)
            m = v.margins
            title: Any = self.mag_fig.title
            title.text = (
                f"Bode magnitude (loop GM {_fmt(m.gain_margin_db)} dB at "
                f"{_fmt(m.gain_margin_omega)} rad/s, PM {_fmt(m.phase_margin_deg)} deg at "
                f"{_fmt(m.phase_margin_omega)} rad/s)"
            )
            mags = np.concatenate([v.out_mag_db, v.err_mag_db])
            top = float(np.max(mags)) + 5.0
            # notches of exact dipoles go to -1000s of dB; show down to 120 dB below the top
            self.mag_fig.y_range.update(start=max(float(np.min(mags)), top - 120.0) - 5.0, end=top)
            if v.swing_band is not None:
                for box in self.swing_boxes:
                    box.update(left=v.swing_band[0], right=v.swing_band[1], visible=True)
            self.status_pane.object = _status(v, self.state)
            self.table_pane.object = _pole_table(v)
            self.comp_pane.object = _comp_list(self.state)
            err = self.state.error
            self.error_pane.object = (
                f'<div id="designer-error" class="designer-error" style="color:#b00">'
                f"{html.escape(err)}</div>"
                if err
                else '<div id="designer-error" class="designer-ok"></div>'
            )
            self._sync_widgets()
        finally:
            self._syncing = False

    def _sync_widgets(self) -> None:
        k = self.state.gain
        lk = math.log10(k)
        if lk < self.gain_slider.start or lk > self.gain_slider.end:
            self.gain_slider.start = min(self.gain_slider.start, math.floor(lk))
            self.gain_slider.end = max(self.gain_slider.end, math.ceil(lk))
        # while the slider drives the gain it is the newest input itself: echoing an older,
        # still-installing value back would make it jump
        if not self._slider_driven:
            self.gain_slider.value = lk
        self.gain_entry.value = f"{k:.6g}"
        gains = self.views.balloon_gains
        if gains is not None and self.state.error is None:
            for w, g in zip(self.k_inputs, gains, strict=True):
                w.value = f"{g:.6g}"
        options = [f"zero {i}: {_complex_text(z)}" for i, z in enumerate(self.state.zeros)]
        options += [f"pole {i}: {_complex_text(p)}" for i, p in enumerate(self.state.poles)]
        self.root_select.options = options
        if options and self.root_select.value not in options:
            self.root_select.value = options[0]

    # ---- layout ---------------------------------------------------------------------------
    def _build(self) -> None:
        s = self.sources
        plant = build_plant(self.state.loop)
        self.locus_fig = figure(
            name="locus",
            width=560,
            height=460,
            title="root locus (drag the green compensator roots; click the locus to set K)",
            x_range=Range1d(start=-1.0, end=1.0),
            y_range=Range1d(start=-1.0, end=1.0),
            tools="pan,wheel_zoom,box_zoom,reset,save",
            x_axis_label="Re s [rad/s]",
            y_axis_label="Im s [rad/s]",
        )
        f = self.locus_fig
        f.patches("xs", "ys", source=s["regions"], fill_color="red", fill_alpha=0.12, line_alpha=0)
        f.multi_line("xs", "ys", source=s["robust"], line_color="gray", line_alpha=0.35)
        f.multi_line("xs", "ys", source=s["branches"], line_color="#1f77b4", line_width=2)
        f.scatter("x", "y", source=s["plant_poles"], marker="x", size=12, line_color="black",
                  line_width=2)
        f.scatter("x", "y", source=s["plant_zeros"], marker="circle", size=10,
                  fill_color=None, line_color="black", line_width=2)
        f.scatter("x", "y", source=s["comp_zeros_conj"], marker="circle", size=12,
                  fill_color=None, line_color="green", line_width=2, line_alpha=0.5)
        f.scatter("x", "y", source=s["comp_poles_conj"], marker="x", size=14,
                  line_color="green", line_width=3, line_alpha=0.5)
        zr = f.scatter("x", "y", source=s["comp_zeros"], marker="circle", size=14,
                       fill_color="white", fill_alpha=0.6, line_color="green", line_width=3)
        pr = f.scatter("x", "y", source=s["comp_poles"], marker="x", size=16,
                       line_color="green", line_width=4)
        f.scatter("x", "y", source=s["cl_poles"], marker="square", size=9, fill_color="magenta",
                  line_color="black")
        f.scatter("x", "y", source=s["pick"], marker="star", size=16, fill_color="orange")
        f.add_layout(Span(location=0, dimension="width", line_color="#bbb", line_width=1))
        f.add_layout(Span(location=0, dimension="height", line_color="#bbb", line_width=1))
        draw = PointDrawTool(renderers=[zr, pr], add=False, drag=True)  # type: ignore[list-item]
        f.add_tools(draw)
        f.toolbar.active_drag = draw
        f.on_event(Tap, self._on_tap)
        s["comp_zeros"].on_change("data", self._on_drag_zero)
        s["comp_poles"].on_change("data", self._on_drag_pole)

        self.step_fig = figure(name="step", width=520, height=300, title="closed-loop step",
                               x_axis_label="t [s]", y_axis_label="output/input [-]",
                               tools="pan,wheel_zoom,box_zoom,reset,save")
        self.step_fig.line("t", "y", source=s["step"], line_width=2)
        self.mag_fig = figure(name="bode-mag", width=540, height=280, x_axis_type="log",
                              y_range=Range1d(start=-100.0, end=10.0),
                              title="Bode magnitude", x_axis_label="omega [rad/s]",
                              y_axis_label="[dB]", tools="pan,wheel_zoom,box_zoom,reset,save")
        self.phase_fig = figure(name="bode-phase", width=540, height=280, x_axis_type="log",
                                x_range=self.mag_fig.x_range, title="Bode phase",
                                x_axis_label="omega [rad/s]", y_axis_label="[deg]",
                                tools="pan,wheel_zoom,box_zoom,reset,save")
        self.mag_fig.line("w", "out_mag", source=s["bode"], legend_label="output/input",
                          line_width=2)
        self.mag_fig.line("w", "err_mag", source=s["bode"], legend_label="error/input",
                          line_width=2, line_color="firebrick")
        self.phase_fig.line("w", "out_phase", source=s["bode"], legend_label="output/input",
                            line_width=2)
        self.phase_fig.line("w", "err_phase", source=s["bode"], legend_label="error/input",
                            line_width=2, line_color="firebrick")
        self.swing_boxes = []
        for fig in (self.mag_fig, self.phase_fig):
            box = BoxAnnotation(left=1, right=1, fill_color="orange", fill_alpha=0.2,
                                visible=False)
            fig.add_layout(box)
            self.swing_boxes.append(box)
            for wm in plant.swing_marks:
                fig.add_layout(Span(location=wm, dimension="height", line_color="orange",
                                    line_dash="dashed"))
            fig.legend.location = "bottom_left"
            fig.legend.label_text_font_size = "9pt"

        # widgets
        lk = math.log10(self.state.gain)
        self.gain_slider = pn.widgets.FloatSlider(
            label="log10 K (loop gain)", start=math.floor(lk) - 3, end=math.ceil(lk) + 3,
            step=0.01, value=lk, css_classes=["gain-slider"], width=300,
        )
        self.gain_slider.param.watch(self._on_slider, "value")
        self.gain_entry = pn.widgets.TextInput(label="K", value="", css_classes=["gain-entry"],
                                               width=140)
        self.gain_entry.param.watch(self._on_gain_text, "value")

        self.k_inputs = [
            pn.widgets.TextInput(label=n, value="", width=90, css_classes=[f"k-input-{n}"])
            for n in ("K1", "K2", "K3")
        ]
        self.k_apply = pn.widgets.Button(label="apply K1/K2/K3", css_classes=["k-apply"])
        self.k_apply.on_click(self._on_k_apply)

        self.param_sliders: list[pn.widgets.FloatSlider] = []
        for name, value in plant.parameters:
            sl = pn.widgets.FloatSlider(label=name, start=0.5 * value, end=2.0 * value,
                                        value=value, step=value / 100, width=300,
                                        css_classes=[f"param-{name}"])
            sl.param.watch(self._param_cb(name), "value_throttled")
            self.param_sliders.append(sl)

        self.expr_input = pn.widgets.TextInput(
            label="loop (balloon, ets6-roll|pitch|yaw or TF expression)",
            value=self.state.loop.expression or "", css_classes=["expr-input"], width=300,
        )
        self.expr_apply = pn.widgets.Button(label="open loop", css_classes=["expr-apply"])
        self.expr_apply.on_click(self._on_expr)
        self.form_select = pn.widgets.Select(
            label="balloon model", options=["simplified", "full"], value=self.state.loop.form,
            visible=self.state.loop.kind == "balloon", width=160, css_classes=["form-select"],
        )
        self.form_select.param.watch(self._on_form, "value")

        self.root_text = pn.widgets.TextInput(label="location (e.g. -2 or -1+2j)", value="-1",
                                              css_classes=["root-location"], width=160)
        self.add_zero = pn.widgets.Button(label="add zero", css_classes=["add-zero"])
        self.add_pole = pn.widgets.Button(label="add pole", css_classes=["add-pole"])
        self.add_zero.on_click(lambda _e: self._edit(AddRoot("zero", self.root_text.value or "")))
        self.add_pole.on_click(lambda _e: self._edit(AddRoot("pole", self.root_text.value or "")))
        self.root_select = pn.widgets.Select(label="compensator root", options=[], width=200)
        self.remove_root = pn.widgets.Button(label="remove", css_classes=["remove-root"])
        self.remove_root.on_click(self._on_remove)

        self.req_inputs = [
            pn.widgets.TextInput(label=label, value="", width=95, css_classes=[f"req-{key}"])
            for key, label in (("zeta_min", "min zeta"), ("ts_max", "max ts [s]"),
                               ("wn_min", "min wn [rad/s]"))
        ]
        self.req_apply = pn.widgets.Button(label="apply requirements", css_classes=["req-apply"])
        self.req_apply.on_click(self._on_requirements)

        rob = self.state.robustness
        self.rob_select = pn.widgets.Select(
            label="robustness parameter",
            options=[_OFF, *robustness_parameters(self.state.loop)],
            value=rob.parameter or _OFF, width=180,
        )
        self.rob_spread = pn.widgets.TextInput(label="+- fraction", value=f"{rob.spread:g}",
                                               width=80)
        self.rob_apply = pn.widgets.Button(label="apply overlay", css_classes=["rob-apply"])
        self.rob_apply.on_click(self._on_robustness)
        self.tune_button = pn.widgets.Button(label="run robust tuner", color="primary",
                                             css_classes=["tune"],
                                             visible=self.state.loop.kind == "balloon")
        self.tune_button.on_click(self._on_tune)

        self.export_json = pn.widgets.FileDownload(
            callback=self._export_json, filename="design.json", label="export design JSON",
            css_classes=["export-json"],
        )
        self.import_json = pn.widgets.FileInput(accept=".json", css_classes=["import-json"])
        self.import_json.param.watch(self._on_import, "value")
        self.export_png = pn.widgets.FileDownload(
            callback=lambda: self._export_fig("png"), filename="designer.png",
            label="export PNG", css_classes=["export-png"],
        )
        self.export_svg = pn.widgets.FileDownload(
            callback=lambda: self._export_fig("svg"), filename="designer.svg",
            label="export SVG", css_classes=["export-svg"],
        )

        self.status_pane = pn.pane.HTML("", css_classes=["status"], width=520)
        self.table_pane = pn.pane.HTML("", css_classes=["poles"], width=520)
        self.comp_pane = pn.pane.HTML("", css_classes=["comp"], width=300)
        self.error_pane = pn.pane.HTML("", css_classes=["error"], width=560)
        self.tune_pane = pn.pane.HTML("", css_classes=["tune-status"], width=340)

        sidebar = pn.Column(
            pn.pane.HTML(f"<h3>flexctl designer</h3><p>{html.escape(plant.label)}</p>"),
            self.expr_input, self.expr_apply, self.form_select,
            self.gain_slider, self.gain_entry,
            pn.pane.HTML("<b>balloon compensator</b>" if self.state.loop.kind == "balloon"
                         else ""),
            pn.Row(*self.k_inputs, visible=self.state.loop.kind == "balloon"),
            pn.Row(self.k_apply, visible=self.state.loop.kind == "balloon"),
            pn.pane.HTML("<b>compensator poles and zeros</b>"),
            self.comp_pane,
            pn.Row(self.root_text, self.add_zero, self.add_pole),
            pn.Row(self.root_select, self.remove_root),
            pn.pane.HTML("<b>plant parameters</b>" if self.param_sliders else ""),
            *self.param_sliders,
            pn.pane.HTML("<b>requirements</b>"),
            pn.Row(*self.req_inputs), self.req_apply,
            pn.Row(self.rob_select, self.rob_spread), self.rob_apply, self.tune_button,
            self.tune_pane,
            pn.Row(self.export_json, self.import_json),
            pn.Row(self.export_png, self.export_svg),
            width=360,
        )
        main = pn.Column(
            self.error_pane,
            pn.Row(pn.pane.Bokeh(self.locus_fig), pn.Column(self.status_pane, self.table_pane)),
            pn.Row(pn.pane.Bokeh(self.step_fig)),
            pn.Row(pn.pane.Bokeh(self.mag_fig), pn.pane.Bokeh(self.phase_fig)),
        )
        self._layout = pn.Row(sidebar, main)
        if not hasattr(self, "layout"):
            self.layout = self._layout

    # ---- callbacks ------------------------------------------------------------------------
    def _on_slider(self, event: Any) -> None:
        if not self._syncing:
            self._slider_driven = True
            self._edit(SetGain(10.0 ** float(event.new)))

    def _on_gain_text(self, event: Any) -> None:
        if not self._syncing:
            self._slider_driven = False
            self._edit(SetGain(str(event.new)))

    def _on_k_apply(self, _event: Any) -> None:
        k1, k2, k3 = (w.value or "" for w in self.k_inputs)
        self._edit(SetBalloonGains(k1, k2, k3))

    def _param_cb(self, name: str) -> Any:
        def cb(event: Any) -> None:
            if not self._syncing:
                self._edit(SetPlantParam(name, float(event.new)))

        return cb

    def _on_expr(self, _event: Any) -> None:
        self._edit(SetLoop(self.expr_input.value or ""))

    def _on_form(self, event: Any) -> None:
        if not self._syncing:
            self._edit(SetLoop(dataclasses.replace(self.state.loop, form=str(event.new))))

    def _on_remove(self, _event: Any) -> None:
        value = self.root_select.value
        if not value:
            return
        kind, rest = str(value).split(" ", 1)
        self._edit(RemoveRoot(kind, int(rest.split(":", 1)[0])))

    def _on_requirements(self, _event: Any) -> None:
        z, t, w = (inp.value for inp in self.req_inputs)
        self._edit(SetRequirements(zeta_min=z, ts_max=t, wn_min=w))

    def _on_robustness(self, _event: Any) -> None:
        par = None if self.rob_select.value == _OFF else str(self.rob_select.value)
        self._edit(SetRobustness(parameter=par, spread=self.rob_spread.value or "",
                                 samples=self.state.robustness.samples))

    def _on_tune(self, _event: Any) -> None:
        """Run the balloon robust tuner (in a worker thread when served) and apply its result."""
        from flexctl.designer.robust import run_balloon_tuner

        state = self.state
        parameter = state.robustness.parameter or "swing_frequency"
        spread = state.robustness.spread
        self.tune_pane.object = '<span id="tune-status" data-state="running">tuning...</span>'
        doc = self._doc
        served = doc is not None and doc.session_context is not None

        def work() -> None:
            result: Any
            try:
                result = run_balloon_tuner(state.loop, parameter, spread, state.gain)
            except FlexctlError as exc:
                result = exc
            if served and doc is not None:
                doc.add_next_tick_callback(lambda: self._tuned(result))
            else:
                self._tuned(result)

        if served:
            threading.Thread(target=work, name="flexctl-tuner", daemon=True).start()
        else:
            work()

    def _tuned(self, result: Any) -> None:
        if isinstance(result, FlexctlError):
            self.tune_pane.object = '<span id="tune-status" data-state="failed">tuner failed</span>'
            self._show_error(str(result))
            return
        k1, k2, k3 = result.compensator.as_tuple()
        self.apply(SetBalloonGains(k1, k2, k3))
        self.tune_pane.object = (
            f'<span id="tune-status" data-state="done" '
            f'data-worst-damping="{result.worst_damping!r}" data-error-db="{result.error_db!r}">'
            f"tuner ({html.escape(result.parameter)} "
            f"+-{result.spread:g}): K1 = {k1:.5g}, K2 = {k2:.5g}, K3 = {k3:.5g}; worst zeta "
            f"{result.worst_damping:.4f}, error at w1 {result.error_db:.2f} dB "
            f"({'feasible' if result.feasible else 'requirement and robustness conflict'})</span>"
        )

    def _on_tap(self, event: Any) -> None:
        x, y = float(event.x), float(event.y)
        xr: Any = self.locus_fig.x_range
        yr: Any = self.locus_fig.y_range
        sx = abs(float(xr.end) - float(xr.start)) or 1.0
        sy = abs(float(yr.end) - float(yr.start)) or 1.0
        # a tap on a compensator root selects it for dragging; it is not a locus pick
        for roots in (self.views.comp_zeros, self.views.comp_poles):
            if roots.size and np.min(((roots.real - x) / sx) ** 2
                                     + ((roots.imag - y) / sy) ** 2) < 0.02**2:
                return
        self._slider_driven = False
        self.apply(PickLocus(complex(x, y), scale=(sx, sy)))

    def _drag(self, kind: str, new: dict[str, Any]) -> None:
        if self._syncing:
            return
        roots = self.state.zeros if kind == "zero" else self.state.poles
        xs, ys = list(new.get("x", [])), list(new.get("y", []))
        if len(xs) < len(roots):  # the draw tool deleted a point
            have = [complex(a, abs(b)) for a, b in zip(xs, ys, strict=False)]
            for i, z in enumerate(roots):
                if i >= len(have) or abs(have[i] - z) > 1e-12 * max(1.0, abs(z)):
                    self.apply(RemoveRoot(kind, i))
                    return
            return
        for i, z in enumerate(roots):
            s = complex(float(xs[i]), float(ys[i]))
            target = complex(s.real, abs(s.imag)) if z.imag else complex(s.real, 0.0)
            if abs(target - z) > 1e-12 * max(1.0, abs(z)):
                self.apply(MoveRoot(kind, i, s))
                return
        if self._worker is None or not self._worker.busy():
            self.refresh()  # snap the sources back (e.g. a real root moved off the axis)

    def _on_drag_zero(self, _attr: str, _old: Any, new: Any) -> None:
        self._drag("zero", new)

    def _on_drag_pole(self, _attr: str, _old: Any, new: Any) -> None:
        self._drag("pole", new)

    def _export_json(self) -> io.StringIO:
        try:
            return io.StringIO(design_file.dumps(self.state))
        except FlexctlError as exc:
            self._show_error(str(exc))
            return io.StringIO(f'{{"error": {html.escape(str(exc))!r}}}')

    def _on_import(self, event: Any) -> None:
        if event.new is None:
            return
        try:
            new = design_file.loads(event.new, current=self.state)
        except FlexctlError as exc:
            self._show_error(str(exc))
            return
        self._slider_driven = False
        self._set_state(new)

    def _export_fig(self, fmt: str) -> io.BytesIO:
        return io.BytesIO(render_figure(self.views, fmt, title=build_plant(self.state.loop).label))
