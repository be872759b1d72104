// Shared helpers of the static pages: JSON requests with readable errors, the header links.
async function api(path, options = {}) {
  const init = Object.assign({ headers: { "Content-Type": "application/json" } }, options);
  if (init.body && typeof init.body !== "string") init.body = JSON.stringify(init.body);
  const response = await fetch(path, init);
  if (response.status === 204) return null;
  const data = await response.json().catch(() => ({}));
  if (!response.ok) {
    const detail = typeof data.detail === "string" ? data.detail : JSON.stringify(data.detail);
    throw new Error(`${response.status}: ${detail}`);
  }
  return data;
}

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else node.setAttribute(key, value);
  }
  for (const child of children) node.append(child instanceof Node ? child : String(child ?? ""));
  return node;
}

function fmt(value, digits = 1) {
  return value === null || value === undefined ? "–" : Number(value).toFixed(digits);
}

async function initHeader() {
  const config = await api("/api/config");
  for (const link of document.querySelectorAll("a.scene")) link.href = config.scene_url;
  return config;
}

function showError(target, error) {
  target.textContent = String(error.message || error);
}
