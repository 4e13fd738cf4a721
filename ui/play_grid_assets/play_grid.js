// Play the cliff: the world's transition table (from the server) is stepped here, so each move
// is drawn at once; every finished episode goes to the server, which checks it against the same
// table before storing it, and stays in the outbox until the server names it as handled (a
// second episode finished before the page's rerun is never lost). Streamlit's component
// protocol (v1) by hand, as in ui/live_figures_assets: ready, render, frame height, value.
"use strict";
const board = document.getElementById("board");
const statusLine = document.getElementById("status");
const flash = document.getElementById("flash");
const KEYS = { ArrowUp: 0, ArrowRight: 1, ArrowDown: 2, ArrowLeft: 3 };

let model = null, modelText = null, maxSteps = 0;
let state = null, steps = [], seen = new Set(), total = 0;
let outbox = [];
let cells = [];

function send(type, extra) {
  window.parent.postMessage({ isStreamlitMessage: true, type, ...extra }, "*");
}

let frameHeight = null;
function fitFrame() {
  const height = Math.ceil(document.body.getBoundingClientRect().height) + 4;
  if (height !== frameHeight) {
    frameHeight = height;
    send("streamlit:setFrameHeight", { height });
  }
}

function build() {
  board.innerHTML = "";
  board.style.gridTemplateColumns = `repeat(${model.cols}, minmax(14px, 44px))`;
  cells = model.kinds.map((kind, s) => {
    const el = document.createElement("div");
    el.className = "cell " + kind;
    el.dataset.state = String(s);
    if (kind === "C" || kind === "G" || kind === "S") el.textContent = kind;
    board.appendChild(el);
    return el;
  });
}

function randomStart() {
  return model.start[Math.floor(Math.random() * model.start.length)];
}

function newEpisode() {
  state = randomStart();
  steps = [];
  total = 0;
  seen = new Set([state]);
  draw();
}

function draw() {
  cells.forEach((el, s) => {
    el.classList.toggle("seen", seen.has(s));
    const agent = el.querySelector(".agent");
    if (s === state && !agent) {
      el.textContent = "";
      const dot = document.createElement("span");
      dot.className = "agent";
      el.appendChild(dot);
    } else if (s !== state && agent) {
      agent.remove();
      const kind = model.kinds[s];
      if (kind === "C" || kind === "G" || kind === "S") el.textContent = kind;
    }
  });
  const waiting = outbox.length ? ` · ${outbox.length} episode(s) on the way to the server` : "";
  statusLine.textContent = `${model.env}: step ${steps.length} of at most ${maxSteps}, return ${total}${waiting}`;
  board.dataset.steps = String(steps.length);
  board.dataset.state = String(state);
  fitFrame();
}

function step(action) {
  if (model === null || state === null) return;
  const outcomes = model.P[state][action];
  let u = Math.random(), k = 0;
  for (; k < outcomes.length - 1; k++) {
    u -= outcomes[k][0];
    if (u < 0) break;
  }
  const [, next, reward, done] = outcomes[k];
  steps.push([state, action, reward, next]);
  total += reward;
  flash.textContent = model.hazard !== null && reward <= model.hazard ? `Fell off the cliff: ${reward}, back to the start.` : "";
  state = next;
  seen.add(state);
  if (done || steps.length >= maxSteps) {
    finish(!done);
    flash.textContent = done ? `Reached the goal in ${steps.length} steps, return ${total}: kept.` :
      `Cut at ${maxSteps} steps, return ${total}: kept.`;
    newEpisode();
    return;
  }
  draw();
}

function finish(cut) {
  if (!steps.length) return;
  const id = Date.now().toString(36) + "-" + Math.random().toString(36).slice(2, 10);
  outbox.push({ id, steps, cut });
  send("streamlit:setComponentValue", { value: { episodes: outbox }, dataType: "json" });
}

document.addEventListener("keydown", (event) => {
  if (event.key in KEYS) {
    event.preventDefault();
    step(KEYS[event.key]);
  }
});
document.querySelectorAll("#pad button").forEach((b) => b.addEventListener("click", () => step(Number(b.dataset.action))));
document.getElementById("end").addEventListener("click", () => {
  if (!steps.length) return;
  finish(true);
  flash.textContent = `Ended at ${steps.length} steps, return ${total}: kept (as cut, not finished).`;
  newEpisode();
});
document.getElementById("discard").addEventListener("click", () => {
  flash.textContent = "Discarded; a new episode starts.";
  newEpisode();
});
document.getElementById("show-pad").addEventListener("click", (event) => {  // it toggles: its label says which way
  const shown = document.getElementById("pad").classList.toggle("shown");
  event.currentTarget.textContent = shown ? "Hide arrow buttons" : "Show arrow buttons";
  event.currentTarget.setAttribute("aria-expanded", String(shown));
  fitFrame();
});
board.addEventListener("click", () => board.focus());

window.addEventListener("message", (event) => {
  if (event.source !== window.parent || !event.data || event.data.type !== "streamlit:render") return;
  const args = event.data.args;
  const acked = new Set(JSON.parse(args.acked || "[]"));
  outbox = outbox.filter((e) => !acked.has(e.id));
  if (args.model !== modelText) {
    modelText = args.model;
    model = JSON.parse(args.model);
    maxSteps = args.max_steps;
    build();
    newEpisode();
    board.focus();
  } else {
    draw();
  }
});
new ResizeObserver(fitFrame).observe(document.body);
send("streamlit:componentReady", { apiVersion: 1 });
