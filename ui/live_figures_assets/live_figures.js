// Live figures: each render updates the same chart nodes with Plotly.react (a diff), so a
// refresh costs the browser a redraw, not a new chart, and keeps the user's zoom and legend
// clicks (layout.uirevision). With a feed (ui/live_feed.py) the frame also draws the run lines
// and keeps lines and charts live itself: it asks the feed for the view at the interval each
// answer names, with no Streamlit rerun, and asks for a rerun when a run's status changes. Streamlit's component protocol (v1) is three messages: ready,
// render (args from Python) and the frame height; it is written here by hand because the
// official helper (streamlit-component-lib) needs a JavaScript build step.
"use strict";
const root = document.getElementById("figures");
const runsRoot = document.getElementById("runs");
const notice = document.getElementById("stale");
const nodes = [];  // per figure slot: {div, plot (Plotly's node in div), chart (a StreamChart, or null: Plotly)}, kept for the frame's life
const CONFIG = { displaylogo: false, responsive: true };
// Streamlit's look for what a figure leaves unset: titles on the left, margins that fit labels.
const TEMPLATE = {
  layout: {
    title: { x: 0, xanchor: "left", font: { size: 15 } },
    xaxis: { automargin: true, gridcolor: "#e6eaf1", zerolinecolor: "#d5dae5" },
    yaxis: { automargin: true, gridcolor: "#e6eaf1", zerolinecolor: "#d5dae5" },
    hoverlabel: { bgcolor: "white" },
  },
};

function send(type, extra) {
  window.parent.postMessage({ isStreamlitMessage: true, type, ...extra }, "*");
}

let frameHeight = null;
function fitFrame() {  // only a new height: each message re-renders the frame's element in the page
  const height = Math.ceil(document.body.getBoundingClientRect().height);
  if (height === frameHeight) return;
  frameHeight = height;
  send("streamlit:setFrameHeight", { height });
}

window.rlinfDraws = { count: 0, totalMs: 0, lastMs: 0 };

function line() {  // one run line; every text goes in as textContent (labels are user text)
  const el = document.createElement("div");
  el.className = "run-line";
  el.innerHTML = '<span class="dot"></span><span class="name"></span><span class="bar"><span></span></span>' +
    '<span class="run-progress"></span><span class="detail"></span>';
  return el;
}

function drawRuns(runs) {
  while (runsRoot.children.length < runs.length) runsRoot.appendChild(line());
  while (runsRoot.children.length > runs.length) runsRoot.lastChild.remove();
  runs.forEach((run, i) => {
    const el = runsRoot.children[i], [dot, name, bar, progress, detail] = el.children;
    el.dataset.run = run.id;
    dot.style.background = run.color;
    if (name.textContent !== run.name) name.textContent = run.name;
    bar.firstChild.style.width = (100 * run.fraction).toFixed(2) + "%";
    bar.firstChild.style.background = run.color;
    if (progress.textContent !== run.progress) progress.textContent = run.progress;
    if (detail.textContent !== run.detail) detail.textContent = run.detail;
  });
}

let plotlyLoaded = null;
function plotly() {  // Plotly, loaded at the first Plotly figure: the live curves' frame never waits for it
  if (!plotlyLoaded) {
    plotlyLoaded = new Promise((resolve, reject) => {
      const script = document.createElement("script");
      script.src = "plotly.min.js";
      script.onload = resolve;
      script.onerror = () => { plotlyLoaded = null; reject(new Error("plotly.min.js did not load")); };
      document.head.appendChild(script);
    });
  }
  return plotlyLoaded;
}

function drop(slot) {
  if (slot.chart) slot.chart.destroy(); else if (window.Plotly) Plotly.purge(slot.plot);
  slot.div.remove();
}

async function drawFigures(figures) {  // a stream spec on a canvas chart, anything else with Plotly
  while (nodes.length > figures.length) drop(nodes.pop());
  await Promise.all(figures.map(async (fig, i) => {
    const stream = fig.kind === "stream";
    let slot = nodes[i];
    if (slot && !!slot.chart !== stream) {  // a slot changed kind: start it again
      drop(slot);
      slot = null;
    }
    if (!slot) {
      const div = document.createElement("div");
      div.className = "figure";
      root.insertBefore(div, nodes[i + 1] ? nodes[i + 1].div : null);
      // a Plotly figure in a box of its own: a grid picture wider than the frame scrolls in it
      const plot = stream ? null : div.appendChild(document.createElement("div"));
      slot = nodes[i] = { div, plot, chart: stream ? new StreamChart(div) : null };
    }
    slot.div.style.width = fig.width;
    if (fig.name && slot.div.getAttribute("aria-label") !== fig.name) {  // "Return curve", not "figure"
      slot.div.setAttribute("role", "figure");
      slot.div.setAttribute("aria-label", fig.name);
    }
    if (stream) return slot.chart.draw(fig);
    slot.plot.style.width = fig.width;
    await plotly();
    return Plotly.react(slot.plot, fig.data, { template: TEMPLATE, ...fig.layout }, CONFIG);
  }));
}

// What the page's last rerun drew (its run table's statuses) and the feed it named.
let feed = null, shownStatuses = "", askedAt = null, reruns = 0, timer = null;
const ASK_AGAIN_MS = 10000;  // a rerun asked for and not come (lost, or the server was busy): ask again
// what the run table shows of each run: a change (a status, a rename) asks for its rerun
const statuses = (runs) => JSON.stringify(runs.map((r) => [r.id, r.status, r.name]));

async function render(view) {  // view: {figures (a list), runs (or null: no feed)}
  const t0 = performance.now();
  if (view.runs) drawRuns(view.runs);
  await drawFigures(view.figures);
  fitFrame();
  const ms = performance.now() - t0, d = window.rlinfDraws;  // read by bench/chromium.py
  window.rlinfDraws = { count: d.count + 1, totalMs: d.totalMs + ms, lastMs: ms };
}

let staleSince = null;
function stale(on) {  // lines and charts from an earlier answer must not look current
  if (on && staleSince === null) {
    staleSince = new Date();
    notice.textContent = "No answer from the server since " + staleSince.toLocaleTimeString() +
      ": the lines and curves below are from then (the page reconnects by itself, or reload it).";
  }
  if (!on) staleSince = null;
  document.body.classList.toggle("stale", on);
  fitFrame();
}

function schedule(every) {  // every: seconds to the next poll (0: at once), null: no polling
  clearTimeout(timer);
  timer = every === null || every === undefined ? null : setTimeout(poll, every * 1000);
}

async function poll() {
  if (!feed) return;
  const asked = feed;
  let view = null;
  try {
    // the token in a header, not the URL: a URL is logged and copied, a capability must not be
    const resp = await fetch(asked.url, { cache: "no-store", headers: { "X-Rlinf-Feed": asked.token } });
    if (resp.ok) view = await resp.json();
  } catch (err) { console.error("live feed:", err); }
  if (asked !== feed) return;  // a rerun named a new feed meanwhile: its own timer runs
  if (view === null) {  // the server restarted or went away: say so, and try again slowly
    stale(true);
    schedule(5);
    return;
  }
  stale(false);
  const now = performance.now();
  if (statuses(view.runs) !== shownStatuses && (askedAt === null || now - askedAt > ASK_AGAIN_MS)) {
    askedAt = now;  // the run table's buttons must follow the status
    send("streamlit:setComponentValue", { value: ++reruns, dataType: "json" });
  }
  pending = view;
  drain();
  schedule(view.every);
}

let shownFeed = null;  // the feed text of the last Streamlit render
function fromArgs(args) {  // a Streamlit render: the figures (JSON text) and, live, the feed
  // the same render again (the feed drew newer since): nothing to do; a new rerun with the same
  // runs (e.g. a curve option changed after training ended) still redraws its figures
  if ((args.feed || null) === shownFeed && args.figures === drawnArgs) return null;
  shownFeed = args.feed || null;
  if (args.feed) {
    feed = JSON.parse(args.feed);
    shownStatuses = statuses(feed.runs);
    askedAt = null;
    // live: ask at once, the render's figures are as old as its script run (a Start's first curve
    // moves as soon as the runs' next chunk is in, not an interval later)
    schedule(feed.every ? 0 : null);
  } else {
    feed = null;
    schedule(null);
  }
  drawnArgs = args.figures;
  return { figures: JSON.parse(args.figures), runs: feed ? feed.runs : null };
}
let drawnArgs = null;  // the figures text last drawn: a re-render with the same text draws nothing

let pending = null, busy = false;
async function drain() {  // render the newest args only: a slow draw never queues stale ones
  if (busy) return;
  busy = true;
  while (pending !== null) {
    const args = pending;
    pending = null;
    try { await render(args); } catch (err) { console.error("live figures:", err); }
  }
  busy = false;
}

function nameFrame(title) {  // Streamlit titles every frame with its component's name: say what this one shows
  if (!title || document.title === title) return;
  document.title = title;
  try { window.frameElement.title = title; } catch (err) { console.error("frame title:", err); }
}

window.addEventListener("message", (event) => {
  if (event.source === window.parent && event.data && event.data.type === "streamlit:render") {
    nameFrame(event.data.args.title);
    const view = fromArgs(event.data.args);
    if (view !== null) { pending = view; drain(); }
  }
});
new ResizeObserver(fitFrame).observe(document.body);
send("streamlit:componentReady", { apiVersion: 1 });
