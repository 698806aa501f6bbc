// The annotation page: episode list, synchronised camera videos, one picker per concept class.
// Every pick is sent at once (PUT /api/episodes/N with that episode's version as last read); saves run one
// after another so each carries the version the previous one of its episode returned. Other annotators'
// saves of other episodes never conflict; each reply refreshes every episode's state in the list. A 409
// (this episode, or the schema, changed elsewhere) stops saving until the page is reloaded from disk.
"use strict";

const $ = (id) => document.getElementById(id);

const S = {
  data: null, // GET /api/dataset
  versions: {}, // episode index → its values' version as this page last read or wrote them
  episodes: [], // summaries, by episode index
  current: null, // GET /api/episodes/N of the selected episode
  active: 0, // highlighted concept class
  selectToken: 0,
  pending: 0,
  queue: Promise.resolve(),
  conflict: false,
};

// --- server ---------------------------------------------------------------------------------------
async function api(method, url, body) {
  const options = { method, headers: {} };
  if (body !== undefined) {
    options.headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(body);
  }
  const response = await fetch(url, options);
  let data;
  try {
    data = await response.json();
  } catch {
    data = { error: `${method} ${url}: HTTP ${response.status}` };
  }
  if (!response.ok) {
    const error = new Error(data.error || `${method} ${url}: HTTP ${response.status}`);
    error.conflict = Boolean(data.conflict);
    throw error;
  }
  return data;
}

function showError(message, conflict) {
  $("error-text").textContent = message;
  $("reload").hidden = !conflict;
  $("error").hidden = false;
}

function clearError() {
  $("error").hidden = true;
}

function setPending(delta) {
  S.pending += delta;
  document.body.dataset.pending = String(S.pending);
}

// --- dataset and list -----------------------------------------------------------------------------
async function loadDataset(keep) {
  const data = await api("GET", "/api/dataset");
  S.data = data;
  S.versions = Object.fromEntries(data.episodes.map((ep) => [ep.index, ep.version]));
  S.episodes = data.episodes;
  S.conflict = false;
  $("dataset-name").textContent = data.name;
  renderCoverage(data.coverage);
  renderList();
  if (!S.episodes.length) return;
  const start = keep ?? nextTodo(-1) ?? 0;
  await selectEpisode(start);
}

function renderCoverage(c) {
  $("coverage").textContent = `${c.complete}/${c.episodes} complete · ${c.partial} partial · ${c.none} none`;
}

function matches(ep) {
  const state = $("state-filter").value;
  if (state === "todo" && ep.state === "complete") return false;
  if (state !== "all" && state !== "todo" && ep.state !== state) return false;
  const text = $("text-filter").value.trim().toLowerCase();
  if (!text) return true;
  return String(ep.index) === text || ep.task.toLowerCase().includes(text);
}

function visible() {
  const current = S.current ? S.current.index : -1;
  return S.episodes.filter((ep) => ep.index === current || matches(ep)).map((ep) => ep.index);
}

function listItem(ep) {
  const li = document.createElement("li");
  li.dataset.episode = ep.index;
  li.innerHTML = '<span class="dot"></span><span class="num"></span><span class="task"></span>';
  li.querySelector(".num").textContent = `#${ep.index}`;
  li.querySelector(".task").textContent = ep.task;
  li.title = ep.task;
  li.addEventListener("click", () => selectEpisode(ep.index));
  updateListItem(ep.index, li);
  return li;
}

function updateListItem(index, li) {
  li = li || document.querySelector(`#episode-list li[data-episode="${index}"]`);
  if (!li) return;
  const ep = S.episodes[index];
  li.querySelector(".dot").className = `dot ${ep.state}`;
  li.dataset.state = ep.state;
  li.classList.toggle("selected", S.current !== null && S.current.index === index);
}

function renderList() {
  const list = $("episode-list");
  list.replaceChildren(...visible().map((i) => listItem(S.episodes[i])));
}

// --- one episode ----------------------------------------------------------------------------------
async function selectEpisode(index) {
  const token = ++S.selectToken;
  let detail;
  try {
    await S.queue; // saves sent before this selection land first, so the episode is read after them
    if (token !== S.selectToken) return;
    detail = await api("GET", `/api/episodes/${index}`);
  } catch (error) {
    showError(error.message, error.conflict);
    return;
  }
  if (token !== S.selectToken) return; // a later selection won
  S.current = detail;
  S.versions[index] = detail.version;
  S.episodes[index] = { ...S.episodes[index], values: detail.values, state: detail.state };
  const missing = S.data.schema.findIndex((c) => !(c.name in detail.values));
  S.active = missing >= 0 ? missing : 0;
  $("episode").hidden = false;
  $("episode-index").textContent = index;
  $("episode-task").textContent = detail.task;
  renderHeader();
  renderConcepts();
  renderList(); // the filter re-applies: an episode finished before this one may leave the list now
  const li = document.querySelector(`#episode-list li[data-episode="${index}"]`);
  if (li) li.scrollIntoView({ block: "nearest" });
  setupVideos(detail);
}

function renderHeader() {
  const badge = $("episode-state");
  badge.textContent = S.current.state;
  badge.className = `badge ${S.current.state}`;
}

function keyFor(j) {
  return j < 9 ? String(j + 1) : j === 9 ? "0" : "";
}

function renderConcepts() {
  const box = $("concepts");
  const { values, suggestion } = S.current;
  box.replaceChildren(
    ...S.data.schema.map((cls, i) => {
      const row = document.createElement("div");
      row.className = `concept${i === S.active ? " active" : ""}`;
      row.dataset.class = cls.name;
      const name = document.createElement("span");
      name.className = "name";
      name.textContent = cls.name;
      row.append(name);
      const choices = [...cls.values.map((v, j) => [v, keyFor(j)]), [null, "u"]];
      for (const [value, key] of choices) {
        const button = document.createElement("button");
        button.type = "button";
        button.dataset.value = value === null ? "" : value;
        const chosen = value === null ? !(cls.name in values) : values[cls.name] === value;
        button.classList.toggle("chosen", chosen);
        button.classList.toggle("suggested", value !== null && suggestion[cls.name] === value);
        button.classList.toggle("unknown", value === null);
        const kbd = document.createElement("kbd");
        kbd.textContent = key;
        button.append(kbd, value === null ? "unknown" : value);
        button.addEventListener("click", (event) => {
          event.currentTarget.blur();
          S.active = i;
          pick(value);
        });
        row.append(button);
      }
      return row;
    }),
  );
  const open = Object.entries(suggestion).some(([k, v]) => values[k] !== v);
  $("suggestion-hint").hidden = !open;
}

// --- picking and saving ---------------------------------------------------------------------------
function pick(value) {
  if (!S.current) return;
  const cls = S.data.schema[S.active];
  const change = { [cls.name]: value };
  applyLocally(change);
  if (S.active < S.data.schema.length - 1) S.active += 1;
  renderConcepts();
  save(S.current.index, change);
}

function acceptSuggestions() {
  if (!S.current) return;
  const change = {};
  for (const [name, value] of Object.entries(S.current.suggestion)) {
    if (S.current.values[name] !== value) change[name] = value;
  }
  if (!Object.keys(change).length) return;
  applyLocally(change);
  renderConcepts();
  save(S.current.index, change);
}

function applyLocally(change) {
  const values = { ...S.current.values };
  for (const [name, value] of Object.entries(change)) {
    if (value === null) delete values[name];
    else values[name] = value;
  }
  S.current.values = values;
}

// Changes sent but not answered, oldest first; a reply's values plus these are what the page shows.
const inflight = [];

function withInflight(index, values) {
  const shown = { ...values };
  for (const entry of inflight) {
    if (entry.index !== index) continue;
    for (const [name, value] of Object.entries(entry.change)) {
      if (value === null) delete shown[name];
      else shown[name] = value;
    }
  }
  return shown;
}

function save(index, change) {
  setPending(+1);
  const entry = { index, change };
  inflight.push(entry);
  $("save-status").textContent = "saving…";
  S.queue = S.queue.then(async () => {
    try {
      if (S.conflict) throw Object.assign(new Error("not saved: an episode changed elsewhere; reload first"), { conflict: true });
      const result = await api("PUT", `/api/episodes/${index}`, { values: change, version: S.versions[index] });
      inflight.splice(inflight.indexOf(entry), 1);
      S.versions[index] = result.version;
      S.episodes[index] = { ...S.episodes[index], ...result.episode };
      result.states.forEach((state, i) => {
        if (i === index || S.episodes[i].state === state) return;
        S.episodes[i] = { ...S.episodes[i], state }; // another annotator's progress
        updateListItem(i);
      });
      if (S.current && S.current.index === index) {
        S.current.values = withInflight(index, result.episode.values);
        S.current.state = result.episode.state;
        renderHeader();
        renderConcepts();
      }
      renderCoverage(result.coverage);
      updateListItem(index);
      $("save-status").textContent = `saved ${new Date().toLocaleTimeString()}`;
    } catch (error) {
      inflight.splice(inflight.indexOf(entry), 1);
      if (error.conflict) S.conflict = true;
      showError(error.message, error.conflict);
      $("save-status").textContent = "not saved";
      if (S.current && S.current.index === index) {
        S.current.values = withInflight(index, S.episodes[index].values); // back to what the file holds
        renderConcepts();
      }
    } finally {
      setPending(-1);
    }
  });
}

// --- navigation -----------------------------------------------------------------------------------
function move(delta) {
  if (!S.current) return;
  const shown = visible();
  const next = shown[shown.indexOf(S.current.index) + delta];
  if (next !== undefined) selectEpisode(next);
}

function nextTodo(from) {
  const n = S.episodes.length;
  for (let k = 1; k <= n; k++) {
    const i = (((from + k) % n) + n) % n;
    if (S.episodes[i].state !== "complete") return i;
  }
  return null;
}

// --- videos: every camera's segment of the shared mp4, one clock ----------------------------------
const V = { videos: [], segments: [], duration: 0, playing: false, frame: 0 };

function setupVideos(detail) {
  const box = $("videos");
  if (box.children.length !== detail.videos.length) {
    box.replaceChildren(
      ...detail.videos.map(() => {
        const figure = document.createElement("figure");
        const video = document.createElement("video");
        video.muted = true;
        video.playsInline = true;
        video.preload = "auto";
        video.addEventListener("ended", () => V.playing && video === V.videos[0] && seek(0, true));
        video.addEventListener("timeupdate", () => video === V.videos[0] && V.playing && keepInWindow());
        video.addEventListener("error", () => showError(`cannot play ${video.dataset.url}: ${videoError(video)}`));
        figure.append(video, document.createElement("figcaption"));
        return figure;
      }),
    );
  }
  V.videos = [...box.querySelectorAll("video")];
  V.segments = detail.videos;
  V.duration = detail.duration;
  detail.videos.forEach((segment, i) => {
    const video = V.videos[i];
    box.children[i].querySelector("figcaption").textContent = segment.camera;
    video.dataset.camera = segment.camera;
    if (video.dataset.url !== segment.url) {
      video.dataset.url = segment.url;
      video.src = segment.url;
    }
    video.playbackRate = Number($("speed").value);
  });
  $("scrub").max = String(V.duration);
  seek(0, true);
}

function videoError(video) {
  const codes = { 1: "aborted", 2: "network error", 3: "decode error", 4: "format not supported" };
  return video.error ? `${codes[video.error.code] || video.error.code} ${video.error.message || ""}` : "unknown";
}

function seek(t, andPlay) {
  t = Math.min(Math.max(t, 0), V.duration);
  V.videos.forEach((video, i) => {
    const target = V.segments[i].start + t;
    if (video.readyState >= 1) video.currentTime = target;
    else video.addEventListener("loadedmetadata", () => (video.currentTime = target), { once: true });
  });
  showTime(t);
  if (andPlay) play();
}

function play() {
  V.playing = true;
  $("play").textContent = "Pause";
  for (const video of V.videos) video.play().catch(() => {}); // a pause() racing play() rejects: harmless
  cancelAnimationFrame(V.frame);
  V.frame = requestAnimationFrame(tick);
}

function pause() {
  V.playing = false;
  $("play").textContent = "Play";
  for (const video of V.videos) video.pause();
}

// Loop inside the episode, never into the next one in the shared file: restart when the lead camera is
// within one animation frame (of media time, at this speed) or half a video frame of the window's end.
// Also run from the lead's timeupdate, which fires where animation frames do not (a background tab).
function keepInWindow() {
  const lead = V.videos[0];
  if (!lead || lead.readyState < 1 || lead.seeking) return null; // before metadata / mid-seek: no clock yet
  const t = lead.currentTime - V.segments[0].start;
  const margin = lead.playbackRate / 60 + 0.5 / S.data.fps;
  if (t >= V.duration - margin || t < -0.25) {
    seek(0, false);
    return null;
  }
  return t;
}

function tick() {
  if (!V.videos.length) return;
  const t = keepInWindow();
  if (t !== null) {
    V.videos.slice(1).forEach((video, i) => {
      const want = V.segments[i + 1].start + t;
      if (video.readyState >= 1 && !video.seeking && Math.abs(video.currentTime - want) > 0.15) {
        video.currentTime = want;
      }
    });
    showTime(t);
  }
  if (V.playing) V.frame = requestAnimationFrame(tick);
}

function showTime(t) {
  $("scrub").value = String(Math.max(t, 0));
  $("clock").textContent = `${Math.max(t, 0).toFixed(1)} / ${V.duration.toFixed(1)} s`;
}

// --- wiring ---------------------------------------------------------------------------------------
$("play").addEventListener("click", (event) => {
  event.currentTarget.blur();
  V.playing ? pause() : play();
});
$("scrub").addEventListener("input", (event) => {
  pause();
  seek(Number(event.target.value), false);
});
$("scrub").addEventListener("change", (event) => event.target.blur());
$("speed").addEventListener("change", (event) => {
  for (const video of V.videos) video.playbackRate = Number(event.target.value);
  event.target.blur();
});
$("state-filter").addEventListener("change", (event) => {
  renderList();
  event.target.blur();
});
$("text-filter").addEventListener("input", renderList);
$("accept").addEventListener("click", (event) => {
  event.currentTarget.blur();
  acceptSuggestions();
});
$("dismiss").addEventListener("click", clearError);
$("reload").addEventListener("click", () => {
  clearError();
  loadDataset(S.current ? S.current.index : undefined).catch((error) => showError(error.message, error.conflict));
});

document.addEventListener("keydown", (event) => {
  if (event.target.matches("input, select, textarea")) {
    if (event.key === "Escape") event.target.blur();
    return;
  }
  if (event.ctrlKey || event.metaKey || event.altKey || !S.current) return;
  const key = event.key;
  if ((key === "Enter" || key === " ") && event.target.matches("button")) return; // the button's own action
  if (event.repeat && !key.startsWith("Arrow")) return; // a held key picks once, not every class in turn
  const classes = S.data.schema;
  if (/^[0-9]$/.test(key)) {
    const j = key === "0" ? 9 : Number(key) - 1;
    const values = classes[S.active].values;
    if (j < values.length) pick(values[j]);
  } else if (key === "u" || key === "U") {
    pick(null);
  } else if (key === "ArrowRight") {
    move(+1);
  } else if (key === "ArrowLeft") {
    move(-1);
  } else if (key === "ArrowDown") {
    S.active = Math.min(S.active + 1, classes.length - 1);
    renderConcepts();
  } else if (key === "ArrowUp") {
    S.active = Math.max(S.active - 1, 0);
    renderConcepts();
  } else if (key === "Enter") {
    acceptSuggestions();
  } else if (key === "n") {
    const next = nextTodo(S.current.index);
    if (next !== null) selectEpisode(next);
  } else if (key === " ") {
    V.playing ? pause() : play();
  } else {
    return;
  }
  event.preventDefault();
});

loadDataset().catch((error) => showError(error.message, error.conflict));
