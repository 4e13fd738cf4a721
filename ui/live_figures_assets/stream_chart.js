// Canvas learning curves (uPlot) for the live view: a refresh hands the chart new arrays
// (setData), about a millisecond for a few thousand points, where a Plotly redraw costs 12-18 ms
// a chart. The chart is rlinf.viz.streaming's spec: one shared x, per run a mean line and a band
// (low/high), optional symlog ticks, dotted marks where a run was changed. Every text is set as
// textContent or drawn on the canvas: names are user text. A chart is re-created only when what
// it is changes (its runs, colours, axis titles, scale), never on a tick.
"use strict";

const GRID = { stroke: "#e6eaf1", width: 1 };
const fromSymlog = (v) => Math.sign(v) * (Math.pow(10, Math.abs(v)) - 1);
// numbers as rlinf.viz.plots.tick_text writes them: "−100,000", never "-1e+05"
const fmt = (v) => (v == null || !isFinite(v) ? "–"
  : (Math.abs(v) >= 1000 ? Math.round(v) : +v.toPrecision(4))
    .toLocaleString("en-US", { maximumFractionDigits: 4 }).replace("-", "\u2212"));

function alpha(color, a) {  // "#rrggbb", "rgb(r, g, b)" or "hsl(h, s%, l%)" (rlinf.viz.plots.run_color) at opacity a
  const hex = /^#([0-9a-f]{6})$/i.exec(color);
  if (hex) {
    const n = parseInt(hex[1], 16);
    return `rgba(${n >> 16}, ${(n >> 8) & 255}, ${n & 255}, ${a})`;
  }
  const rgb = /^(rgb|hsl)\(([^)]+)\)$/.exec(color);
  return rgb ? `${rgb[1]}a(${rgb[2]}, ${a})` : color;
}

const xName = (fig) => fig.x_title.split(",")[0];  // "episode", or the steps axis without its window

function shape(fig) {  // what, changed, needs a new chart: its runs and x quantity (titles and scale do not)
  return JSON.stringify([xName(fig), fig.series.map((s) => [s.name, s.color])]);
}

function spaced(u, ticks, px = 14) {  // the largest magnitudes first, none closer than px to another
  const kept = [];
  for (const t of [...ticks].sort((a, b) => Math.abs(b) - Math.abs(a))) {
    const at = u.valToPos(t, "y");
    if (kept.every((k) => Math.abs(u.valToPos(k, "y") - at) >= px)) kept.push(t);
  }
  return kept.sort((a, b) => a - b);
}

function linearSplits(lo, hi, incr) {  // ticks at multiples of the increment uPlot chose
  if (!(incr > 0) || !isFinite(lo) || !isFinite(hi)) return [];  // a flat or empty series: no ticks
  const out = [], digits = Math.min(20, Math.max(0, -Math.floor(Math.log10(incr)) + 1));
  for (let v = Math.ceil(lo / incr) * incr; v <= hi + incr * 1e-9; v += incr) out.push(+v.toFixed(digits));
  return out;
}

function axisSize(u, values, i, cycle) {  // as wide as its widest tick: "−10,000" is never cut at the left
  const axis = u.axes[i];
  if (cycle > 1) return axis._size;
  let size = (axis.ticks.show === false ? 0 : axis.ticks.size) + axis.gap;
  if (values && values.length) {
    u.ctx.font = axis.font[0];
    size += Math.max(...values.map((v) => u.ctx.measureText(String(v)).width)) / (devicePixelRatio || 1);
  }
  return Math.ceil(Math.max(size, 40)) + 2;
}

function lastValue(data) {  // the newest drawn value of a column: the legend's before any hover
  for (let i = data.length - 1; i >= 0; i--) if (data[i] != null && isFinite(data[i])) return data[i];
  return null;
}

function columns(fig) {
  const data = [fig.x];
  for (const s of fig.series) data.push(s.mean, s.lo, s.hi);
  return data;
}

class StreamChart {
  constructor(node) {  // zoom: drag across the chart; a double click shows everything again
    this.node = node;
    node.classList.add("stream");
    node.innerHTML = '<div class="chart-title"></div><div class="chart-band"></div><div class="chart-plot"></div>' +
      '<div class="chart-x"></div><div class="chart-tip"></div>';
    [this.title, this.band, this.plot, this.xTitle, this.tip] = node.children;
    this.fig = null;
    this.u = null;
    this.key = null;
    this.zoomed = false;  // the user dragged a zoom: refreshes keep it until a double click
    new ResizeObserver(() => this.u && this.u.setSize(this.size())).observe(node);
  }

  size() {
    return { width: Math.max(200, this.node.clientWidth), height: this.fig.series.length && this.node.clientWidth < 500 ? 220 : 260 };
  }

  draw(fig) {
    this.fig = fig;
    this.title.textContent = fig.title || "";
    this.title.style.display = fig.title ? "" : "none";
    this.band.textContent = fig.y_title + " · shaded: " + fig.band_label;
    this.xTitle.textContent = fig.x_title;
    const key = shape(fig);
    if (key !== this.key || !this.u) {
      (window.rlinfCreated = window.rlinfCreated || []).push(key);  // read by tests: when and why
      this.create(fig);
      this.key = key;
    } else {
      const { min, max } = this.u.scales.x;
      this.u.setData(columns(fig));  // y fits the data again (the scale may have changed)
      if (this.u.cursor.idx == null) this.u.setLegend({ idx: null });  // the latest values
      if (this.zoomed) this.u.setScale("x", { min, max });  // the episodes the user zoomed in on
    }
  }

  destroy() {
    if (this.u) this.u.destroy();
    this.u = null;
  }

  create(fig) {
    this.destroy();
    this.zoomed = false;
    const chart = this;  // every function below reads the latest spec (chart.fig): a tick may change the scale
    // no cursor on the chart (idx null): the legend shows each run's latest value, not "–"
    const shown = (u, v, i, idx) => (idx == null ? lastValue(u.data[i]) : v);
    const value = (u, v, i, idx) => {
      const y = shown(u, v, i, idx);
      return fmt(chart.fig.symlog && y != null ? fromSymlog(y) : y);
    };
    const series = [{ label: xName(fig), value: (u, v, i, idx) => fmt(shown(u, v, i, idx)) }];
    const bands = [];
    fig.series.forEach((s, i) => {
      series.push({ label: s.name, stroke: s.color, width: 2, spanGaps: true, points: { show: false }, value });
      for (const edge of ["low", "high"]) {  // the band's edges: drawn as its fill only, not in the legend
        series.push({ label: `${s.name} (band ${edge})`, stroke: "transparent", spanGaps: true, points: { show: false } });
      }
      bands.push({ series: [3 * i + 3, 3 * i + 2], fill: alpha(s.color, 0.2) });
    });
    const yAxis = {
      grid: GRID,
      size: axisSize,
      // symlog: ticks in the data's units at 0, ±1, ±10, ... (rlinf.viz.plots); else uPlot's increments
      splits: (u, i, lo, hi, incr) => (chart.fig.symlog
        ? (chart.fig.ticks ? spaced(u, chart.fig.ticks[0].filter((t) => t >= lo && t <= hi)) : [])
        : linearSplits(lo, hi, incr)),
      values: (u, splits) => splits.map((t) => {
        if (!chart.fig.symlog) return fmt(t);
        const at = chart.fig.ticks ? chart.fig.ticks[0].indexOf(t) : -1;
        return at >= 0 ? chart.fig.ticks[1][at] : fmt(fromSymlog(t));
      }),
    };
    const opts = {
      ...this.size(),
      // y fitted by the spec (rlinf.viz.plots.fitted_range): the means whole, not the band's tails
      scales: { x: { time: false }, y: { range: (u, lo, hi) => chart.fig.y_range || [lo, hi] } },
      series,
      bands,
      axes: [{ grid: GRID }, yAxis],
      legend: { live: true },
      cursor: { drag: { x: true, y: false }, points: { show: false } },
      hooks: {
        draw: [(u) => chart.drawMarks(u)],
        setCursor: [(u) => chart.showTip(u)],
        setSelect: [(u) => { if (u.select.width > 0) chart.zoomed = true; }],
      },
    };
    this.u = new uPlot(opts, columns(fig), this.plot);
    this.u.root._uplot = this.u;  // read by bench/chromium.py
    this.u.root.insertBefore(this.xTitle, this.u.root.querySelector(".u-legend"));  // under the x axis
    this.u.over.addEventListener("dblclick", () => { this.zoomed = false; });
    // the band edges' legend rows say nothing: only the runs' means are listed
    this.u.root.querySelectorAll(".u-legend .u-series").forEach((row, i) => {
      if (i > 0 && (i - 1) % 3 !== 0) row.style.display = "none";
    });
  }

  drawMarks(u) {  // dotted vertical lines, a small triangle on top
    const { ctx } = u, { top, height } = u.bbox, dpr = devicePixelRatio || 1;
    ctx.save();
    for (const m of this.fig.marks) {
      const x = Math.round(u.valToPos(m.x, "x", true));
      if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) continue;
      ctx.strokeStyle = ctx.fillStyle = m.color;
      ctx.lineWidth = dpr;
      ctx.setLineDash([3 * dpr, 3 * dpr]);
      ctx.beginPath(); ctx.moveTo(x, top); ctx.lineTo(x, top + height); ctx.stroke();
      ctx.setLineDash([]);
      ctx.beginPath(); ctx.moveTo(x - 5 * dpr, top); ctx.lineTo(x + 5 * dpr, top); ctx.lineTo(x, top + 8 * dpr); ctx.fill();
    }
    ctx.restore();
  }

  showTip(u) {  // a mark's text while the cursor is within 4 px of it
    const left = u.cursor.left;
    const near = left == null || left < 0 ? [] : this.fig.marks.filter((m) => Math.abs(u.valToPos(m.x, "x") - left) <= 4);
    this.tip.style.display = near.length ? "block" : "none";
    if (near.length) {
      this.tip.textContent = near.map((m) => m.text).join("\n");
      this.tip.style.left = Math.min(left + u.over.offsetLeft + 8, this.node.clientWidth - 220) + "px";
      this.tip.style.top = u.over.offsetTop + 4 + "px";
    }
  }
}
window.StreamChart = StreamChart;
