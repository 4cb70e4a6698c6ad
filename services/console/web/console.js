// The ConceptTree operator console: polls the console service's JSON API (docs/CONSOLE.md) and
// sends the operator's actions. Plain JavaScript, no libraries, no external requests.
'use strict';

const $ = (id) => document.getElementById(id);
const state = { episode: '', after: 0, events: [], decisionId: '', treeModel: '', tree: null, skills: [] };

function status(text, error) {
  $('status').textContent = text;
  $('status').className = error ? 'error' : '';
}

async function api(path) {
  const r = await fetch(path);
  const body = await r.json();
  if (!r.ok) throw new Error(body.error || r.statusText);
  return body;
}

async function act(path, body) {
  body.operator = $('operator').value;
  const r = await fetch(path, {
    method: 'POST',
    headers: { 'Content-Type': 'application/json', 'X-CT-Console': '1' },
    body: JSON.stringify(body),
  });
  const out = await r.json();
  if (!r.ok) throw new Error(out.error || r.statusText);
  return out;
}

function cell(row, text) {
  const td = document.createElement('td');
  td.textContent = text;
  row.appendChild(td);
  return td;
}

function short(name, prefix) { return (name || '').replace(prefix, '').toLowerCase(); }

// ---- robots ----
async function refreshRobots() {
  const r = await api('/api/robots');
  const body = $('robots').tBodies[0];
  body.textContent = '';
  for (const robot of r.robots || []) {
    const tr = body.insertRow();
    cell(tr, robot.robotId);
    cell(tr, robot.connected ? 'yes' : 'no');
    cell(tr, robot.estopped ? 'LATCHED' : 'clear');
    cell(tr, robot.atObservationPose ? 'yes' : 'no');
    const td = cell(tr, '');
    const b = document.createElement('button');
    b.className = robot.estopped ? '' : 'danger';
    b.textContent = robot.estopped ? 'Reset e-stop' : 'E-stop';
    b.addEventListener('click', () => estop(robot.robotId, robot.estopped));
    td.appendChild(b);
  }
}

async function estop(robot, reset) {
  try {
    if (reset) {
      const reason = prompt('Why is it safe to reset the e-stop of ' + robot + '?');
      if (!reason) return;
      await act('/api/estop/reset', { robot, reason });
    } else {
      await act('/api/estop', { robot, reason: 'console' });
    }
    status(reset ? 'e-stop reset' : 'e-stop sent');
  } catch (e) { status(e.message, true); }
}

// ---- episode ----
function watch(id) {
  state.episode = id;
  state.after = 0;
  state.events = [];
  $('events').textContent = '';
  $('episode-input').value = id;
  $('audit-episode').value = id;
}

function pendingApproval() {
  // The last awaiting_approval event that nothing answered yet.
  let pending = null;
  for (const ev of state.events) {
    const k = short(ev.kind, 'EPISODE_EVENT_');
    if (k === 'awaiting_approval') pending = ev;
    else if (pending && ['approved', 'override', 'command', 'ended', 'aborting', 'estop'].includes(k)) pending = null;
  }
  return pending;
}

async function refreshEpisode() {
  if (!state.episode) return;
  const r = await api('/api/events?episode=' + encodeURIComponent(state.episode) + '&after=' + state.after + '&wait_ms=200');
  for (const ev of r.events) {
    state.events.push(ev);
    state.after = Math.max(state.after, Number(ev.eventSequence));
    const li = document.createElement('li');
    li.textContent = short(ev.kind, 'EPISODE_EVENT_') + ' · step ' + ev.step + ' · ' + (ev.detail || '');
    $('events').appendChild(li);
    if (short(ev.kind, 'EPISODE_EVENT_') === 'decision' && ev.decisionId) showDecision(ev.decisionId);
  }
  const p = pendingApproval();
  $('pending').hidden = !p;
  if (p) {
    $('pending-skill').textContent = p.skill;
    $('pending-decision').textContent = p.decisionId;
    $('pending-why').textContent = (p.detail || '').includes('uncertainty gate') ? '(uncertainty gate)' : '';
  }
  try {
    const rep = await api('/api/report?episode=' + encodeURIComponent(state.episode));
    renderSteps(rep.report || {});
  } catch (e) { /* not started yet */ }
}

function renderSteps(report) {
  const body = $('steps').tBodies[0];
  body.textContent = '';
  for (const s of report.steps || []) {
    const tr = body.insertRow();
    tr.className = 'clickable';
    cell(tr, s.step);
    cell(tr, s.predictedSkill);
    cell(tr, s.executedSkill + (s.overridden ? ' (override)' : '') + (s.gated ? ' (gated)' : ''));
    cell(tr, short(s.commandState, 'COMMAND_STATE_'));
    cell(tr, Number(s.minMargin || 0).toFixed(3));
    cell(tr, Number(s.pathConfidence || 0).toFixed(3));
    cell(tr, s.decisionId);
    tr.addEventListener('click', () => showDecision(s.decisionId));
  }
}

async function control(action) {
  try {
    await act('/api/control', { episode: state.episode || $('episode-input').value, action });
    status(action + ' sent');
  } catch (e) { status(e.message, true); }
}

// ---- decision ----
function fillSkills(skills) {
  if (JSON.stringify(skills) === JSON.stringify(state.skills)) return;
  state.skills = skills;
  for (const id of ['override-skill', 'diagnose-skill', 'cf-skill']) {
    const sel = $(id);
    sel.textContent = '';
    for (const s of skills) {
      const o = document.createElement('option');
      o.value = o.textContent = s;
      sel.appendChild(o);
    }
  }
}

async function showDecision(id) {
  if (!id) return;
  try {
    const r = await api('/api/decision?id=' + encodeURIComponent(id));
    const d = r.decision;
    state.decisionId = d.decisionId;
    $('decision-id').textContent = d.decisionId;
    $('leaf-skill').textContent = d.skill;
    $('model-version').textContent = d.modelVersion;
    $('margin').textContent = Number(d.minMargin).toFixed(4);
    $('confidence').textContent = Number(d.pathConfidence).toFixed(4);
    $('frame').src = Number(d.frameId) > 0 ? '/api/frame?id=' + d.frameId : '';
    const path = $('path');
    path.textContent = '';
    for (const st of (d.path && d.path.steps) || []) {
      const li = document.createElement('li');
      li.className = 'step';
      const name = (st.copy === 'CONCEPT_COPY_HISTORY' ? 'prev_' : '') + st.conceptName;
      li.dataset.concept = name;
      const label = document.createElement('span');
      label.textContent = name;
      const bar = document.createElement('div');
      bar.className = 'bar';
      const fill = document.createElement('div');
      fill.className = 'fill';
      fill.style.width = (100 * Math.min(1, Math.max(0, st.value))).toFixed(1) + '%';
      const thr = document.createElement('div');
      thr.className = 'threshold';
      thr.style.left = (100 * Math.min(1, Math.max(0, st.threshold))).toFixed(1) + '%';
      bar.append(fill, thr);
      const value = document.createElement('span');
      value.textContent = Number(st.value).toFixed(3);
      const side = document.createElement('span');
      side.textContent = st.value > st.threshold ? '> ' + Number(st.threshold).toFixed(3) : '≤ ' + Number(st.threshold).toFixed(3);
      li.append(label, bar, value, side);
      path.appendChild(li);
    }
    await showTree(d.modelVersion, d.path);
  } catch (e) { status(e.message, true); }
}

async function showTree(model, path) {
  if (model !== state.treeModel) {
    const r = await api('/api/tree?model=' + encodeURIComponent(model));
    state.tree = r.tree;
    state.treeModel = model;
    fillSkills(r.tree.classes || []);
  }
  drawTree(state.tree, path);
}

function drawTree(tree, path) {
  const svg = $('tree');
  svg.textContent = '';
  const nodes = new Map(tree.nodes.map((n) => [n.id, n]));
  const onPath = new Set(((path && path.steps) || []).map((s) => s.node));
  if (path) onPath.add(path.leaf);
  const pos = new Map();
  let leafX = 0, maxDepth = 0;
  const place = (id, depth) => {
    const n = nodes.get(id);
    maxDepth = Math.max(maxDepth, depth);
    if (n.left < 0) { pos.set(id, { x: leafX++, y: depth }); return; }
    place(n.left, depth + 1);
    place(n.right, depth + 1);
    pos.set(id, { x: (pos.get(n.left).x + pos.get(n.right).x) / 2, y: depth });
  };
  place(0, 0);
  const W = 170, H = 56, ns = 'http://www.w3.org/2000/svg';
  svg.setAttribute('width', leafX * W + 20);
  svg.setAttribute('height', (maxDepth + 1) * H + 20);
  const at = (id) => ({ x: 10 + pos.get(id).x * W + W / 2, y: 10 + pos.get(id).y * H + 12 });
  for (const n of tree.nodes) {
    if (n.left < 0) continue;
    for (const c of [n.left, n.right]) {
      const a = at(n.id), b = at(c);
      const l = document.createElementNS(ns, 'line');
      l.setAttribute('x1', a.x); l.setAttribute('y1', a.y); l.setAttribute('x2', b.x); l.setAttribute('y2', b.y);
      if (onPath.has(n.id) && onPath.has(c)) l.setAttribute('class', 'on-path');
      svg.appendChild(l);
    }
  }
  for (const n of tree.nodes) {
    const p = at(n.id);
    const g = document.createElementNS(ns, 'g');
    g.setAttribute('class', 'node' + (onPath.has(n.id) ? ' on-path' : ''));
    g.dataset.node = n.id;
    const r = document.createElementNS(ns, 'rect');
    r.setAttribute('x', p.x - W / 2 + 3); r.setAttribute('y', p.y - 11); r.setAttribute('width', W - 6); r.setAttribute('height', 24);
    const t = document.createElementNS(ns, 'text');
    t.setAttribute('x', p.x - W / 2 + 6); t.setAttribute('y', p.y + 4);
    if (n.left < 0) {
      let best = 0;
      n.value.forEach((v, i) => { if (v > n.value[best]) best = i; });
      t.textContent = tree.classes[best];
    } else {
      t.textContent = tree.features[n.feature] + ' ≤ ' + Number(n.threshold).toFixed(3);
    }
    const title = document.createElementNS(ns, 'title');
    title.textContent = t.textContent + ' (node ' + n.id + ', ' + n.samples + ' samples)';
    g.append(r, t, title);
    svg.appendChild(g);
  }
}

async function tool(kind) {
  if (!state.decisionId) return status('choose a decision first', true);
  try {
    let out;
    if (kind === 'diagnose') out = await act('/api/diagnose', { id: state.decisionId, expected: $('diagnose-skill').value });
    if (kind === 'counterfactual') out = await act('/api/counterfactual', { id: state.decisionId, skill: $('cf-skill').value });
    if (kind === 'intervene') {
      const edits = {};
      for (const part of $('intervene-edit').value.split(',')) {
        const [k, v] = part.split('=');
        if (k && v !== undefined) edits[k.trim()] = v.trim();
      }
      out = await act('/api/intervene', { id: state.decisionId, edits });
    }
    $('tool-output').textContent = JSON.stringify(out, null, 2);
  } catch (e) { $('tool-output').textContent = e.message; }
}

// ---- audit ----
async function audit(ev) {
  ev.preventDefault();
  const q = new URLSearchParams();
  for (const [k, v] of new FormData($('audit-form'))) if (v) q.append(k, v);
  try {
    const r = await api('/api/audit?' + q.toString());
    const body = $('audit-results').tBodies[0];
    body.textContent = '';
    for (const d of r.decisions) {
      const tr = body.insertRow();
      tr.className = 'clickable audit-row';
      tr.dataset.decision = d.decisionId;
      cell(tr, d.decisionId);
      cell(tr, d.episodeId);
      cell(tr, d.step);
      cell(tr, d.skill);
      cell(tr, d.expectedSkill);
      cell(tr, Number(d.minMargin).toFixed(3));
      cell(tr, d.intervened ? 'yes' : '');
      tr.addEventListener('click', () => showDecision(d.decisionId));
    }
    status(r.decisions.length + ' decision(s)');
  } catch (e) { status(e.message, true); }
}

// ---- wiring ----
$('watch-btn').addEventListener('click', () => watch($('episode-input').value.trim()));
for (const b of document.querySelectorAll('button[data-action]')) b.addEventListener('click', () => control(b.dataset.action));
$('estop-all').addEventListener('click', () => estop('', false));
$('approve-btn').addEventListener('click', async () => {
  try {
    const out = await act('/api/approve', { episode: state.episode, decision: $('pending-decision').textContent });
    status('approved: ' + out.skill);
  } catch (e) { status(e.message, true); }
});
$('override-btn').addEventListener('click', async () => {
  try {
    await act('/api/override', { episode: state.episode, decision: $('pending-decision').textContent,
                                 skill: $('override-skill').value, reason: $('override-reason').value });
    status('override stored');
  } catch (e) { status(e.message, true); }
});
$('diagnose-btn').addEventListener('click', () => tool('diagnose'));
$('cf-btn').addEventListener('click', () => tool('counterfactual'));
$('intervene-btn').addEventListener('click', () => tool('intervene'));
$('audit-form').addEventListener('submit', audit);

const fromUrl = new URLSearchParams(location.search).get('episode');
if (fromUrl) watch(fromUrl);

async function tick() {
  try {
    await refreshRobots();
    await refreshEpisode();
  } catch (e) { status(e.message, true); }
  setTimeout(tick, 500);
}
tick();
