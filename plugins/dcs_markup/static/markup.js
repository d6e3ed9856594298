// The mark-up page: one frame of the take at a time, its landmarks dragged along the model,
// each drop journaled by the server at once. window.markup is the page's state, for tests.

import { Viewer } from './viewer.js';

const $ = (id) => document.getElementById(id);
const COLOURS = {
  normal: [0.35, 0.95, 0.45, 1], low: [1.0, 0.35, 0.3, 1], edited: [0.45, 0.65, 1.0, 1],
  proposed: [1.0, 0.75, 0.3, 1], selected: [1.0, 1.0, 0.45, 1],
};

class ApiError extends Error {
  constructor(status, message) { super(message); this.status = status; }
}

async function request(method, path, body, binary) {
  const opts = { method, headers: {} };
  if (body !== undefined) { opts.headers['Content-Type'] = 'application/json'; opts.body = JSON.stringify(body); }
  const res = await fetch(path, opts);
  if (!res.ok) {
    let msg = `${res.status} ${res.statusText}`;
    try { msg = (await res.json()).error || msg; } catch (e) { /* not JSON */ }
    throw new ApiError(res.status, msg);
  }
  return binary ? res.arrayBuffer() : res.json();
}

const api = {
  get: (path) => request('GET', path),
  binary: (path) => request('GET', path, undefined, true),
  post: (path, body) => request('POST', path, body || {}),
};

class Markup {
  constructor() {
    this.viewer = new Viewer($('canvas'));
    this.take = null;
    this.frame = 0;
    this.rows = [];          // [{id, name, xyz, confidence, edited, proposed}]
    this.projectedFrom = null;
    this.selected = null;
    this.drag = null;
    this.loading = 0;
    this.loadToken = 0;
    this.lastFrameMs = null;
    this.switches = [];      // every frame switch: {frame, ms, fetch_ms}, for the benchmark
    this.generic = { frame: null };
    this.ahead = new Map();  // frame -> promise of its model, for the neighbours of this frame
    this.ready = this.start();
  }

  // ---------------------------------------------------------------- start

  async start() {
    this.take = await api.get('/api/take');
    document.title = `dcsflow mark-up: ${this.take.store}`;
    $('store').textContent = `${this.take.store} · ${this.take.node}`;
    $('scrub').max = this.take.frames - 1;
    $('frame').max = this.take.frames - 1;
    $('of').textContent = `of ${this.take.frames}`;
    $('show-generic').disabled = !this.take.generic;
    if (!this.take.generic) $('show-generic').parentElement.title = 'this store has no conformed generic mesh';
    this.wire();
    await this.goto(0, false);
    this.refreshLow();
    this.refreshPending();
  }

  wire() {
    const canvas = $('canvas');
    canvas.addEventListener('contextmenu', (e) => e.preventDefault());
    canvas.addEventListener('pointerdown', (e) => this.pointerDown(e));
    canvas.addEventListener('pointermove', (e) => this.pointerMove(e));
    canvas.addEventListener('pointerup', (e) => this.pointerUp(e));
    canvas.addEventListener('wheel', (e) => { e.preventDefault(); this.viewer.zoom(e.deltaY); this.draw(); }, { passive: false });
    new ResizeObserver(() => this.draw()).observe(canvas);
    $('prev').onclick = () => this.step(-1);
    $('next').onclick = () => this.step(1);
    $('scrub').oninput = () => this.goto(+$('scrub').value, false);
    $('frame').onchange = () => this.goto(+$('frame').value, false);
    $('undo').onclick = () => this.undo(false);
    $('redo').onclick = () => this.undo(true);
    $('keep').onclick = () => this.keepProjected();
    $('stored').onclick = () => this.goto(this.frame, false);
    $('reset').onclick = () => { this.viewer.frameView(); this.draw(); };
    $('show-generic').onchange = () => this.toggleGeneric();
    $('show-labels').onchange = () => this.draw();
    $('rerun').onclick = () => this.rerun();
    window.addEventListener('keydown', (e) => this.key(e));
  }

  key(e) {
    if (e.target.tagName === 'INPUT' && e.target.type === 'number') return;
    const k = e.key.toLowerCase();
    if ((e.ctrlKey || e.metaKey) && k === 'z') { e.preventDefault(); this.undo(e.shiftKey); }
    else if ((e.ctrlKey || e.metaKey) && k === 'y') { e.preventDefault(); this.undo(true); }
    else if (e.ctrlKey || e.metaKey || e.altKey) return;
    else if (k === 'arrowright' || k === '.') { e.preventDefault(); this.step(1); }
    else if (k === 'arrowleft' || k === ',') { e.preventDefault(); this.step(-1); }
    else if (k === 'home') this.goto(0, false);
    else if (k === 'end') this.goto(this.take.frames - 1, false);
    else if (k === 'k') this.keepProjected();
    else if (k === 's') this.goto(this.frame, false);
    else if (k === 'c') $('carry').checked = !$('carry').checked;
    else if (k === 'w' && this.take.generic) { $('show-generic').checked = !$('show-generic').checked; this.toggleGeneric(); }
    else if (k === 'l') { $('show-labels').checked = !$('show-labels').checked; this.draw(); }
    else if (k === 'f') { this.viewer.frameView(); this.draw(); }
  }

  // ---------------------------------------------------------------- frames

  step(delta) {
    const f = this.frame + delta;
    if (f < 0 || f >= this.take.frames) return;
    this.goto(f, delta === 1 && $('carry').checked);
  }

  // carry: start from the current frame's landmarks projected onto the new frame's model
  async goto(frame, carry) {
    frame = Math.max(0, Math.min(this.take.frames - 1, Math.round(frame)));
    const t0 = performance.now();
    const from = this.frame;
    const token = ++this.loadToken;  // a later goto (a fast scrub) wins over this one
    this.loading++;
    try {
      const [model, stored, projected] = await Promise.all([
        this.modelOf(frame), api.get(`/api/frames/${frame}/landmarks`),
        carry ? api.get(`/api/frames/${frame}/projected?from=${from}`) : null]);
      if (token !== this.loadToken) return;
      const tFetched = performance.now();
      this.frame = frame;
      this.viewer.setModel(model);
      this.setRows(stored, projected);
      if ($('show-generic').checked) await this.loadGeneric();
      $('scrub').value = frame;
      $('frame').value = frame;
      this.draw();
      await new Promise(requestAnimationFrame);
      this.lastFrameMs = performance.now() - t0;
      this.switches.push({ frame, ms: this.lastFrameMs, fetch_ms: tFetched - t0 });
      this.prefetch(frame + 1);
      this.prefetch(frame - 1);
      this.say(carry ? `frame ${frame}: landmarks of frame ${from} projected onto this model — drag to correct, K keeps them all, S shows the stored ones`
        : `frame ${frame}`);
    } catch (e) {
      this.fail(e);
    } finally {
      this.loading--;
    }
  }

  // the model of a frame, from the neighbours fetched ahead if it is one of them
  modelOf(frame) {
    const ahead = this.ahead.get(frame);
    this.ahead.delete(frame);
    return ahead || api.binary(`/api/frames/${frame}/model`);
  }

  prefetch(frame) {
    if (frame < 0 || frame >= this.take.frames || this.ahead.has(frame)) return;
    const wanted = new Set([this.frame - 1, this.frame + 1]);
    for (const f of [...this.ahead.keys()]) if (!wanted.has(f)) this.ahead.delete(f);
    const p = api.binary(`/api/frames/${frame}/model?ahead`);
    p.catch(() => this.ahead.delete(frame));  // asked again, with its error shown, when it is needed
    this.ahead.set(frame, p);
  }

  setRows(stored, projected) {
    const edited = new Map(stored.landmarks.map((r) => [r.id, r]));
    this.projectedFrom = projected ? projected.from : null;
    this.rows = stored.landmarks.map((r) => ({ ...r, proposed: false }));
    if (projected) {
      for (const p of projected.landmarks) {
        const row = this.rows.find((r) => r.id === p.id);
        if (p.xyz && !edited.get(p.id).edited) { row.xyz = p.xyz; row.proposed = true; row.moved_mm = p.moved_mm; }
      }
    }
    $('keep').hidden = $('stored').hidden = !this.rows.some((r) => r.proposed);
    $('banner').hidden = this.projectedFrom === null;
    $('banner').textContent = this.projectedFrom === null ? '' : `projected from frame ${this.projectedFrom} (not saved yet)`;
    this.showWarnings(stored.warnings);
    this.table();
  }

  // the warnings recorded about this frame ([{node, item, frame, text, values}]), under the frame's
  // controls; a warning's values on hover
  showWarnings(warnings) {
    const list = $('warnings');
    list.replaceChildren();
    for (const w of warnings) {
      const li = document.createElement('li');
      li.textContent = `${w.item}: ${w.text}`;
      li.title = Object.entries(w.values).map(([k, v]) => `${k}: ${JSON.stringify(v)}`).join('\n');
      list.appendChild(li);
    }
    list.hidden = !warnings.length;
  }

  async toggleGeneric() {
    this.viewer.showGeneric = $('show-generic').checked;
    if (this.viewer.showGeneric) {
      try { await this.loadGeneric(); } catch (e) { this.fail(e); }
    }
    this.draw();
  }

  async loadGeneric() {
    if (this.generic.frame === this.frame) return;
    this.viewer.setGeneric(await api.binary(`/api/frames/${this.frame}/generic`));
    this.generic.frame = this.frame;
  }

  // ---------------------------------------------------------------- drawing

  state(row) {
    if (row.id === this.selected) return 'selected';
    if (row.proposed) return 'proposed';
    if (row.edited) return 'edited';
    return row.confidence < this.take.low_confidence ? 'low' : 'normal';
  }

  draw() {
    const v = this.viewer;
    if (v.pick.dirty || !v.pick.region) v.prepare(this.rows.filter((r) => r.xyz).map((r) => r.xyz));
    const shown = this.rows.filter((r) => r.xyz && v.visible(r.xyz));
    v.setMarkers(shown.map((r) => ({ xyz: r.xyz, colour: COLOURS[this.state(r)], size: r.id === this.selected ? 13 : 10 })));
    v.render();
    const layer = $('labels');
    layer.replaceChildren();
    if (!$('show-labels').checked) return;
    const rect = layer.getBoundingClientRect();
    for (const r of shown) {
      const s = v.screenOf(r.xyz);
      const span = document.createElement('span');
      span.textContent = r.id;
      span.title = r.name;
      span.className = this.state(r);
      span.style.left = `${s.x - rect.left}px`;
      span.style.top = `${s.y - rect.top}px`;
      layer.appendChild(span);
    }
  }

  table() {
    const body = $('landmarks').tBodies[0];
    body.replaceChildren();
    for (const r of this.rows) {
      const tr = document.createElement('tr');
      tr.className = this.state(r);
      const tag = r.proposed ? `proj. ${r.moved_mm === null ? 'off' : r.moved_mm.toFixed(1) + ' mm'}` : r.edited ? 'edited' : '';
      for (const text of [r.id, r.name, r.confidence.toFixed(2), tag]) {
        const td = document.createElement('td');
        td.textContent = text;
        tr.appendChild(td);
      }
      tr.onclick = () => { this.selected = r.id; this.table(); this.draw(); };
      body.appendChild(tr);
    }
  }

  say(text) { $('status').textContent = text; $('status').className = ''; }

  fail(e) {
    $('status').textContent = e instanceof ApiError ? `refused: ${e.message}` : `error: ${e.message}`;
    $('status').className = 'error';
  }

  // ---------------------------------------------------------------- dragging

  landmarkAt(x, y) {
    let best = null, bestD = 12;
    for (const r of this.rows) {
      if (!r.xyz || !this.viewer.visible(r.xyz)) continue;
      const s = this.viewer.screenOf(r.xyz);
      const d = Math.hypot(s.x - x, s.y - y);
      if (d < bestD) { best = r; bestD = d; }
    }
    return best;
  }

  pointerDown(e) {
    $('canvas').setPointerCapture(e.pointerId);
    const row = e.button === 0 && !e.shiftKey ? this.landmarkAt(e.clientX, e.clientY) : null;
    if (row) {
      this.selected = row.id;
      this.drag = { kind: 'landmark', row, start: row.xyz, moved: false };
      this.table();
    } else {
      this.drag = { kind: e.button === 0 && !e.shiftKey ? 'rotate' : 'pan', x: e.clientX, y: e.clientY };
    }
  }

  pointerMove(e) {
    const d = this.drag;
    if (!d) return;
    if (d.kind === 'landmark') {
      const p = this.viewer.pickAt(e.clientX, e.clientY);
      if (p) { d.row.xyz = p; d.moved = true; this.draw(); }
      return;
    }
    const dx = e.clientX - d.x, dy = e.clientY - d.y;
    d.x = e.clientX; d.y = e.clientY;
    if (d.kind === 'rotate') this.viewer.rotate(dx, dy); else this.viewer.pan(dx, dy);
    this.draw();
  }

  async pointerUp(e) {
    const d = this.drag;
    this.drag = null;
    if (!d || d.kind !== 'landmark' || !d.moved) return;
    await this.save([{ landmark: d.row.id, xyz: d.row.xyz }], () => { d.row.xyz = d.start; });
  }

  async save(edits, revert) {
    try {
      const res = await api.post('/api/edit', { frame: this.frame, edits });
      for (const done of res.done) {
        const row = this.rows.find((r) => r.id === done.landmark);
        row.xyz = done.xyz; row.edited = true; row.proposed = false; row.confidence = 1;
      }
      this.say(`saved: ${edits.map((x) => x.landmark).join(', ')} at frame ${this.frame} (journal entry ${res.done[res.done.length - 1].seq})`);
      this.afterEdit();
    } catch (e) {
      if (revert) revert();
      this.fail(e);
    }
    this.table();
    this.draw();
  }

  keepProjected() {
    const edits = this.rows.filter((r) => r.proposed).map((r) => ({ landmark: r.id, xyz: r.xyz }));
    if (edits.length) this.save(edits, null);
  }

  async undo(redo) {
    try {
      const res = await api.post(redo ? '/api/redo' : '/api/undo');
      this.say(`${res.op}: landmark ${res.landmark} at frame ${res.frame}`);
      if (res.frame === this.frame) {
        const stored = await api.get(`/api/frames/${this.frame}/landmarks`);
        const proposed = new Map(this.rows.filter((r) => r.proposed).map((r) => [r.id, r]));
        this.setRows(stored, null);
        for (const row of this.rows) {  // keep what was still only proposed on this frame
          const p = proposed.get(row.id);
          if (p && !row.edited) { row.xyz = p.xyz; row.proposed = true; row.moved_mm = p.moved_mm; }
        }
        this.table();
        this.draw();
      }
      this.afterEdit();
    } catch (e) {
      this.fail(e);
    }
  }

  afterEdit() {
    clearTimeout(this.pendingTimer);
    this.pendingTimer = setTimeout(() => { this.refreshPending(); this.refreshLow(); }, 400);
  }

  // ---------------------------------------------------------------- panels

  async refreshLow() {
    try {
      const low = await api.get('/api/low');
      $('low-count').textContent = `(${low.count} frames under ${low.threshold})`;
      const list = $('low');
      list.replaceChildren();
      for (const f of low.frames) {
        const li = document.createElement('li');
        li.textContent = `frame ${f.frame}: ${f.landmarks.join(', ')} (worst ${f.worst.toFixed(2)})`;
        li.onclick = () => this.goto(f.frame, false);
        list.appendChild(li);
      }
    } catch (e) { this.fail(e); }
  }

  async refreshPending() {
    try {
      const p = await api.get('/api/rerun');
      this.pending = p;
      const box = $('pending');
      if (!p.known) { box.textContent = p.why; $('rerun').disabled = true; return; }
      const nodes = Object.entries(p.nodes);
      box.replaceChildren();
      if (!nodes.length) box.textContent = 'nothing: the store is up to date with the journal';
      for (const [node, s] of nodes) {
        const div = document.createElement('div');
        div.textContent = `${node}: ${s.stale} of ${s.stale + s.fresh} items`;
        div.title = s.reasons.join('\n');
        box.appendChild(div);
      }
      $('rerun').disabled = p.running || !nodes.length;
      this.showProgress(p.progress);
      if (p.running) setTimeout(() => this.refreshPending(), 500);
    } catch (e) { this.fail(e); }
  }

  showProgress(progress) {
    $('rerun-log').textContent = progress.log || '';
    // the edited frame drawn again each time a node computed it alone, and once its items are done
    const edited = progress.running ? `${progress.edited_first}|${progress.edited_done}` : '';
    if (progress.running && edited !== this.editedShown && (progress.edited_first || progress.edited_done))
      this.goto(this.frame, false);
    this.editedShown = edited;
    if (this.wasRunning && !progress.running) {
      this.say(progress.returncode === 0 ? 'rerun done' : `rerun failed (exit ${progress.returncode}): see its log`);
      this.goto(this.frame, false);
      this.refreshLow();
    }
    this.wasRunning = progress.running;
  }

  async rerun() {
    try {
      const progress = await api.post('/api/rerun');
      this.wasRunning = progress.running;
      $('rerun').disabled = true;
      this.say('rerunning the graph on this store…');
      setTimeout(() => this.refreshPending(), 1000);
    } catch (e) { this.fail(e); }
  }

  // for tests: where a landmark is on the page
  screenOf(id) {
    const row = this.rows.find((r) => r.id === id);
    return row && row.xyz ? this.viewer.screenOf(row.xyz) : null;
  }
}

window.markup = new Markup();
