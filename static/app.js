// Shared helpers of the static pages: JSON requests with readable errors, the header links,
// and the live event feed (/api/events).

// An HTTP error of the API: `status`, and `fields` ({field: message}) when `detail` is
// FastAPI's list of located errors (a refused job parameter, a malformed annotation).
class ApiError extends Error {
  constructor(status, detail) {
    const list = Array.isArray(detail) ? detail : null;
    const text = list ? list.map((e) => `${fieldOf(e)}: ${e.msg}`).join("; ")
      : (typeof detail === "string" ? detail : JSON.stringify(detail));
    super(`${status}: ${text}`);
    this.status = status;
    this.fields = {};
    for (const e of list || []) this.fields[fieldOf(e)] = e.msg;
  }
}

function fieldOf(error) {
  const loc = (error.loc || []).filter((part) => part !== "body" && part !== "params");
  return loc.join(".") || "request";
}

async function api(path, options = {}) {
  const init = Object.assign({ headers: { "Content-Type": "application/json" } }, options);
  if (init.body && typeof init.body !== "string") init.body = JSON.stringify(init.body);
  const response = await fetch(path, init);
  if (response.status === 204) return null;
  const data = await response.json().catch(() => ({}));
  if (!response.ok) throw new ApiError(response.status, data.detail);
  return data;
}

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else if (value !== undefined && value !== null && value !== false) node.setAttribute(key, value);
  }
  for (const child of children) node.append(child instanceof Node ? child : String(child ?? ""));
  return node;
}

function fmt(value, digits = 1) {
  return value === null || value === undefined ? "–" : Number(value).toFixed(digits);
}

let appConfig = null;

async function initHeader() {
  appConfig = await api("/api/config");
  for (const link of document.querySelectorAll("a.scene")) link.href = appConfig.scene_url;
  return appConfig;
}

// The 3D scene opened on a run (its address carries ?run=...).
function sceneLink(runId) {
  const url = new URL(appConfig ? appConfig.scene_url : "/", location.href);
  url.searchParams.set("run", runId);
  return url.href;
}

function showError(target, error) {
  target.textContent = String(error.message || error);
}

// Follow the app's changes as they happen (server-sent events from /api/events):
// `handlers` maps a topic (annotations, runs, jobs) to a function of the event; `resync`
// reloads what the page shows, and runs each time the feed opens (what changed before it was
// open, or during a break, is not replayed). The header shows whether the page is live;
// document.body.dataset.live is "open" once it is.
function live(handlers, resync = null) {
  const source = new EventSource(`/api/events?topics=${Object.keys(handlers).join(",")}`);
  for (const [topic, handler] of Object.entries(handlers))
    source.addEventListener(topic, (message) => handler(JSON.parse(message.data)));
  const badge = el("span", {class: "live", title: "changes made elsewhere appear here"}, "connecting");
  document.querySelector("header")?.append(badge);
  source.addEventListener("open", () => {
    document.body.dataset.live = "open";
    badge.textContent = "● live";
    badge.classList.remove("off");
    if (resync) resync();
  });
  source.addEventListener("error", () => {
    document.body.dataset.live = "reconnecting";
    badge.textContent = "○ reconnecting";
    badge.classList.add("off");
  });
  return source;
}

// Keep `item` in `map` (by its id) unless the map holds a copy at least as new: copies of one
// thing come from listings and from the live feed, in any order, and the one with the higher
// `revision` wins whichever arrived last. Returns whether `item` was kept.
function keepNewer(map, item) {
  const held = map.get(item.id);
  if (held && !(item.revision > held.revision)) return false;
  map.set(item.id, item);
  return true;
}

// Wraps `fetcher` (a function returning a promise) so that an answer overtaken by the answer
// of a later call is dropped (resolves to `inOrder.STALE`): a listing fetched again on every
// live event then never replaces a newer listing with an older one that arrived late.
function inOrder(fetcher) {
  let issued = 0, shown = 0;
  return async (...args) => {
    const ticket = ++issued;
    const answer = await fetcher(...args);
    if (ticket < shown) return inOrder.STALE;
    shown = ticket;
    return answer;
  };
}
inOrder.STALE = Symbol("overtaken by a later answer");
