// Live figures: each render updates the same chart nodes with Plotly.react (a diff), so a
// refresh costs the browser a redraw, not a new chart, and keeps the user's zoom and legend
// clicks (layout.uirevision). Streamlit's component protocol (v1) is three messages: ready,
// render (args from Python) and the frame height; it is written here by hand because the
// official helper (streamlit-component-lib) needs a JavaScript build step.
"use strict";
const root = document.getElementById("figures");
const nodes = [];  // one div per figure slot, kept for the life of the component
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
  const height = Math.ceil(root.getBoundingClientRect().height);
  if (height === frameHeight) return;
  frameHeight = height;
  send("streamlit:setFrameHeight", { height });
}

window.rlinfDraws = { count: 0, totalMs: 0, lastMs: 0 };
let drawn = null;  // the figures text last drawn: a re-render with the same text draws nothing

async function render(args) {
  if (args.figures === drawn) return;
  const t0 = performance.now();
  const figures = JSON.parse(args.figures);
  while (nodes.length < figures.length) {
    const div = document.createElement("div");
    div.className = "figure";
    root.appendChild(div);
    nodes.push(div);
  }
  while (nodes.length > figures.length) {
    const div = nodes.pop();
    Plotly.purge(div);
    div.remove();
  }
  await Promise.all(figures.map((fig, i) => {
    nodes[i].style.width = fig.width;
    return Plotly.react(nodes[i], fig.data, { template: TEMPLATE, ...fig.layout }, CONFIG);
  }));
  drawn = args.figures;
  fitFrame();
  const ms = performance.now() - t0, d = window.rlinfDraws;  // read by bench/chromium.py
  window.rlinfDraws = { count: d.count + 1, totalMs: d.totalMs + ms, lastMs: ms };
}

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

window.addEventListener("message", (event) => {
  if (event.source === window.parent && event.data && event.data.type === "streamlit:render") {
    pending = event.data.args;
    drain();
  }
});
new ResizeObserver(fitFrame).observe(root);
send("streamlit:componentReady", { apiVersion: 1 });
