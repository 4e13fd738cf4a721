"""JS probes for whether a page reads well: text cut by its box, and numbers drawn with a
hyphen-minus. Each is a page function returning a list of findings (strings a test can print),
run in the page and in every same-origin frame (the live view's curves and run lines, the play
grid), so a finding names what a user would see cut."""

from __future__ import annotations

CLIPPED = r"""() => {
  // Text a user needs, each in the box that would cut it: labels, buttons, selected options
  // (multiselect tags, a selectbox's input), run lines, table cells, expander and tab titles.
  const SELECTORS = [
    "[data-testid=stWidgetLabel] p", "[data-testid=stWidgetLabel] label", "label p",
    "button", "button p", "[data-baseweb=tag] span", "[data-baseweb=select] [title]",
    "[data-testid=stPageLink] span", "summary p", "[data-baseweb=tab] p",
    "[data-testid=stMetricValue] div", "[data-testid=stMetricLabel] p",
    "table th", "table td", ".run-line .name", ".run-line .detail", ".run-line .run-progress",
    "[data-testid=stText]", "span[title]",
    "input[role=combobox]", "input[type=text]", "input[type=number]",
    "[data-testid=stCaptionContainer]", "[data-testid=stMarkdownContainer] p",
  ];
  const out = [];
  const seen = new Set();
  // text shown to screen readers only (ui.icon_buttons' names): clipped to nothing on purpose
  const forReaders = (el) => {
    for (let a = el; a; a = a.parentElement) if (getComputedStyle(a).clipPath === "inset(50%)") return true;
    return false;
  };
  const docs = [document, ...[...document.querySelectorAll("iframe")].flatMap((f) => {
    try { return f.contentDocument ? [f.contentDocument] : []; } catch (e) { return []; } })];
  for (const doc of docs) {
    for (const sel of SELECTORS) {
      for (const el of doc.querySelectorAll(sel)) {
        if (seen.has(el) || !el.getClientRects().length || forReaders(el)) continue;  // hidden: not read
        seen.add(el);
        const style = getComputedStyle(el);
        if (style.visibility === "hidden") continue;
        // an input's text is its value (a selectbox's choice, a typed number)
        const text = (el.tagName === "INPUT" ? el.value : el.innerText || el.textContent || "").trim();
        if (!text) continue;
        // 1 px of slack: sub-pixel text widths round up in scrollWidth
        const r = el.getBoundingClientRect();
        if (!el.clientWidth || r.right <= 0) continue;  // a collapsed sidebar's: off the screen
        const wide = el.scrollWidth > el.clientWidth + 1 && style.overflowX !== "visible";
        if (wide) {
          out.push(`${sel}: "${text.slice(0, 60)}" ${el.scrollWidth} px in ${el.clientWidth} px`);
          continue;
        }
        // or cut by an ancestor that hides what leaves it sideways (a tag in a select's box)
        for (let a = el.parentElement; a && a !== doc.body; a = a.parentElement) {
          if (getComputedStyle(a).overflowX === "visible") continue;
          const box = a.getBoundingClientRect();
          if (r.right > box.right + 1 || r.left < box.left - 1) {
            const px = (a, b) => `${Math.round(a)}..${Math.round(b)} px`;
            const where = `${px(r.left, r.right)} cut by its box at ${px(box.left, box.right)}`;
            out.push(`${sel}: "${text.slice(0, 60)}" ${where}`);
            break;
          }
        }
      }
    }
    // and anything else drawn with an ellipsis that shows it (a selectbox's chosen value)
    for (const el of doc.querySelectorAll("body *")) {
      if (seen.has(el) || !el.clientWidth || el.scrollWidth <= el.clientWidth + 1) continue;
      if (getComputedStyle(el).textOverflow !== "ellipsis" || el.getBoundingClientRect().right <= 0) continue;
      if (forReaders(el)) continue;
      seen.add(el);
      const text = (el.innerText || el.textContent || "").trim().slice(0, 60);
      out.push(`ellipsis: "${text}" ${el.scrollWidth} px in ${el.clientWidth} px`);
    }
  }
  return out;
}"""
"""Every visible text element whose content is wider (or, with overflow hidden, taller) than
its box: scrollWidth > clientWidth, the box that would show an ellipsis or cut the line."""

AXES_CUT = r"""() => {
  // Axis ticks: a plotly tick outside its chart's box is cut by the page (the phone's
  // "·10,000"); a canvas chart's y tick wider than the axis it is drawn in is cut at the left.
  const out = [];
  const docs = [document, ...[...document.querySelectorAll("iframe")].flatMap((f) => {
    try { return f.contentDocument ? [f.contentDocument] : []; } catch (e) { return []; } })];
  for (const doc of docs) {
    for (const plot of doc.querySelectorAll(".js-plotly-plot")) {
      const box = plot.getBoundingClientRect();
      if (!box.width) continue;
      const TICKS = ".xtick text, .ytick text, .cbaxis text, .colorbar text, .g-xtitle text, .g-ytitle text";
      for (const t of plot.querySelectorAll(TICKS)) {
        const r = t.getBoundingClientRect();
        if (!r.width) continue;
        if (r.left < box.left - 1 || r.right > box.right + 1 || r.top < box.top - 1 || r.bottom > box.bottom + 1)
          out.push(`plotly tick or title "${t.textContent}" at ${Math.round(r.left)}..${Math.round(r.right)} px`
            + ` outside ${Math.round(box.left)}..${Math.round(box.right)} px`);
      }
    }
    for (const root of doc.querySelectorAll(".uplot")) {
      const u = root._uplot;
      if (!u) continue;
      const ctx = doc.createElement("canvas").getContext("2d");
      u.axes.forEach((axis, i) => {
        if (!axis._values || axis.side % 2 === 0) return;  // the y axis (left): the one a tick can overflow
        ctx.font = (axis.font && axis.font[0]) || "12px system-ui";
        const room = axis._size - (axis.ticks && axis.ticks.show !== false ? axis.ticks.size : 0) - axis.gap;
        for (const v of axis._values) {
          const w = ctx.measureText(String(v)).width;
          if (w > room + 1) out.push(`canvas y tick "${v}" ${Math.round(w)} px in ${Math.round(room)} px`);
        }
      });
    }
  }
  return out;
}"""
"""Ticks a page cuts: plotly's outside their chart's box, a canvas chart's wider than its axis."""

HYPHENS = r"""() => {
  // A hyphen-minus before a digit in any drawn number: chart ticks, cell texts, legends,
  // hover-free legend values, the canvas charts' ticks and legend values.
  const out = [];
  const bad = /(^|[\s(\[=:,])-\d|\de-\d/;
  const docs = [document, ...[...document.querySelectorAll("iframe")].flatMap((f) => {
    try { return f.contentDocument ? [f.contentDocument] : []; } catch (e) { return []; } })];
  for (const doc of docs) {
    for (const t of doc.querySelectorAll(".js-plotly-plot svg text")) {
      if (bad.test(t.textContent)) out.push(`plotly text "${t.textContent}"`);
    }
    for (const root of doc.querySelectorAll(".uplot")) {
      const u = root._uplot;
      for (const axis of (u ? u.axes : [])) {
        for (const v of axis._values || []) if (bad.test(String(v))) out.push(`canvas tick "${v}"`);
      }
      for (const v of root.querySelectorAll(".u-value")) {
        if (bad.test(v.textContent)) out.push(`legend "${v.textContent}"`);
      }
    }
  }
  return out;
}"""
"""Drawn numbers written with a hyphen-minus ("-20,000", "-7e-2") instead of the minus sign."""
