// TTC-X live view: draws /ttcx/network as SVG and updates it from the dashboard's server-sent
// events (/api/events). Plain JavaScript, no library, nothing fetched from outside.
// window.ttcx holds what the page drew (tests and scripts read it): rendered[step] = the
// Date.now() at which the fused state of that step was first drawn.
'use strict';
const NS = 'http://www.w3.org/2000/svg';
const $ = (id) => document.getElementById(id);
const ttcx = window.ttcx = {network: null, state: null, rendered: {}, events: 0, opens: 0,
                            drawnLinks: 0, drawMs: null};
let links = {};      // id -> {el, cover, closed, title, a, b}
let nodes = {};      // id -> [x, y] (SVG frame: y down)
let cams = {};       // id -> {el, label}
let unit = 1;
let shown = {};      // part of the page -> the JSON it was last drawn from (redrawn on change only)
function changed(part, value) {
  const j = JSON.stringify(value);
  if (shown[part] === j) return false;
  shown[part] = j;
  return true;
}

// a camera id as shown (an OSM-made junction id can run to 200 characters): at most 16
// characters, the rest behind an ellipsis; the full id is in the element's title
function shortId(id) { return id.length <= 16 ? id : id.slice(0, 15) + '\u2026'; }

function el(tag, attrs, parent) {
  const e = document.createElementNS(NS, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}
function clear(id) { const g = $(id); while (g.firstChild) g.removeChild(g.firstChild); return g; }
function fmtTime(s) {
  if (s === null || s === undefined) return '–';
  const d = Math.floor(s / 86400), r = s - 86400 * d;
  const p = (x) => String(Math.floor(x)).padStart(2, '0');
  return (d ? 'day ' + (d + 1) + ' ' : '') + p(r / 3600) + ':' + p(r % 3600 / 60) + ':' + p(r % 60);
}
function colour(ratio) {  // green -> yellow -> red
  const t = Math.max(0, Math.min(1, ratio));
  const c = t < 0.5 ? [46 + (224 - 46) * 2 * t, 158 + (176 - 158) * 2 * t, 68 - 68 * 2 * t]
    : [224 + (215 - 224) * (2 * t - 1), 176 - (176 - 48) * (2 * t - 1), 31 * (2 * t - 1)];
  return 'rgb(' + c.map(Math.round).join(',') + ')';
}

// -- the network: drawn once per network ----------------------------------------------------
function drawNetwork(net) {
  const t0 = performance.now();
  ttcx.network = net;
  shown = {};
  $('netname').textContent = net.name + (net.coordinates === 'layout' ? ' (drawn layout)' : '');
  nodes = {};
  for (const n of net.nodes) nodes[n.id] = [n.x, -n.y];
  const xs = net.nodes.map((n) => n.x), ys = net.nodes.map((n) => -n.y);
  const lengths = net.links.map((l) => {
    const a = nodes[l.from], b = nodes[l.to];
    return Math.hypot(b[0] - a[0], b[1] - a[1]);
  }).filter((v) => v > 0).sort((p, q) => p - q);
  unit = lengths.length ? lengths[Math.floor(lengths.length / 2)] : 100;
  const pad = unit * 0.6;
  const x0 = Math.min(...xs) - pad, y0 = Math.min(...ys) - pad;
  $('map').setAttribute('viewBox', [x0, y0, Math.max(...xs) - x0 + pad,
                                     Math.max(...ys) - y0 + pad].join(' '));
  const gl = clear('g-links'), gc = clear('g-cover'), gx = clear('g-closed');
  clear('g-route');
  links = {};
  // each direction on its own side: the right, or the left where traffic keeps left
  const off = unit * 0.05 * (net.lefthand ? -1 : 1);
  for (const l of net.links) {
    const a = nodes[l.from], b = nodes[l.to];
    const len = Math.hypot(b[0] - a[0], b[1] - a[1]) || 1;
    // shifted to the driver's side of the line between the nodes, shortened at the nodes
    const nx = -(b[1] - a[1]) / len * off, ny = (b[0] - a[0]) / len * off;
    const s = Math.min(0.12, unit * 0.12 / len);
    const p = [a[0] + (b[0] - a[0]) * s + nx, a[1] + (b[1] - a[1]) * s + ny,
               b[0] - (b[0] - a[0]) * s + nx, b[1] - (b[1] - a[1]) * s + ny];
    const at = {x1: p[0], y1: p[1], x2: p[2], y2: p[3], 'vector-effect': 'non-scaling-stroke'};
    const cover = el('line', Object.assign({class: 'cover', 'stroke-width': 11, 'data-link': l.id}, at), gc);
    const closed = el('line', Object.assign({class: 'closed', 'stroke-width': 9, 'data-link': l.id}, at), gx);
    const line = el('line', Object.assign({class: 'link st-unknown', 'data-link': l.id,
                                           'stroke-width': 2 + Math.min(l.lanes, 4),
                                           stroke: '#b8b8b8'}, at), gl);
    const title = el('title', {}, line);
    title.textContent = l.id + ': no state yet';
    links[l.id] = {el: line, cover, closed, title, spec: l, a: l.from, b: l.to};
  }
  const gn = clear('g-nodes');
  for (const n of net.nodes) {
    const c = el('circle', {cx: nodes[n.id][0], cy: nodes[n.id][1], r: unit * 0.05,
                            class: 'node ' + (n.kind || ''), 'vector-effect': 'non-scaling-stroke'}, gn);
    el('title', {}, c).textContent = 'node ' + n.id + ' (' + n.kind + ')';
  }
  const gk = clear('g-cams'), gt = clear('g-labels');
  cams = {};
  const placed = [];
  for (const c of net.cameras) {
    const p = nodes[c.node];
    const e = el('circle', {cx: p[0], cy: p[1], r: unit * 0.13, class: 'camera UNKNOWN',
                            'data-camera': c.id, 'vector-effect': 'non-scaling-stroke',
                            'stroke-width': 1.5}, gk);
    el('title', {}, e).textContent = 'camera ' + c.id + ' at node ' + c.node;
    // cameras on junctions a few metres apart (SUMO splits a junction for its U-turn): each
    // label one line below the last one labelled there, not on top of it
    const near = placed.filter((q) => Math.hypot(q[0] - p[0], q[1] - p[1]) < unit * 0.5).length;
    placed.push(p);
    const label = el('text', {x: p[0] + unit * 0.16, y: p[1] - unit * 0.16 + near * unit * 0.26,
                              'font-size': unit * 0.22, 'stroke-width': unit * 0.04}, gt);
    label.textContent = 'C' + shortId(c.id);
    el('title', {}, label).textContent = 'camera ' + c.id;
    cams[c.id] = {el: e, label, spec: c};
  }
  // operator's choices
  const cs = $('op-cam'); cs.innerHTML = '';
  for (const c of net.cameras) cs.add(new Option('camera ' + c.id, c.id));
  cs.onchange = fillOrientations; fillOrientations();
  const ls = $('op-link'); ls.innerHTML = '';
  for (const l of net.links) ls.add(new Option(l.id, l.id));
  ttcx.drawnLinks = document.querySelectorAll('#g-links .link').length;
  ttcx.drawMs = performance.now() - t0;
}
function fillOrientations() {
  const net = ttcx.network, os = $('op-ori');
  os.innerHTML = '';
  const c = net && net.cameras.find((x) => x.id === $('op-cam').value);
  if (c) for (const o of c.orientations) os.add(new Option(o.index + ': ' + o.name, o.index));
}

// -- the state: every push --------------------------------------------------------------
function update(s) {
  ttcx.state = s;
  const net = ttcx.network;
  const sim = s.clock.sim_s;
  $('clock').textContent = sim !== null ? fmtTime(sim) + ' sim' :
    new Date(s.clock.wall * 1000).toISOString().substr(11, 8) + ' UTC';
  $('step').textContent = 'step ' + (s.fused_step === null ? '–' : s.fused_step) +
    (s.fused && s.fused.warmup ? ' (predictor warm-up)' : '');
  let notice = '';
  if (s.waiting_for_network !== null) {
    notice = 'Waiting for the network on /ttcx/network (' + s.waiting_for_network.toFixed(0) +
      ' s so far): is the bridge or the network server running?';
  } else if (s.stale) {
    notice = s.last_message_age_s === null ? 'No message from the graph yet.' :
      'No message from the graph for ' + s.last_message_age_s.toFixed(0) + ' s.';
  }
  showNotice(notice);
  $('op-mode').textContent = s.operator_actions ?
    'operator actions on (token required)' : 'read-only (no token file configured)';
  if (!net) return;
  // links: volume colour, status style, travel time on hover
  const f = s.fused;
  if (f) {
    // colour: volume as a share of the busiest link now (hover gives veh/h)
    const top = Math.max(1, ...f.volumes.filter((v) => v !== null));
    net.links.forEach((l, i) => {
      const L = links[l.id], st = f.statuses[i], v = f.volumes[i], tt = f.travel_times[i];
      const cls = 'link st-' + st;
      if (L.el.getAttribute('class') !== cls) L.el.setAttribute('class', cls);
      const c = v === null ? '#b8b8b8' : colour(v / top);
      if (L.el.getAttribute('stroke') !== c) L.el.setAttribute('stroke', c);
      L.title.textContent = l.id + ': ' + (v === null ? '–' : v.toFixed(0)) + ' veh/h, ' +
        'travel time ' + (tt === null ? '–' : tt.toFixed(1) + ' s') + ', ' + st;
    });
    if (!(f.step in ttcx.rendered)) ttcx.rendered[f.step] = Date.now();
  }
  // cameras: state colour, covered links, probability bars
  const covered = {};
  const box = $('cameras');
  for (const c of net.cameras) {
    const cs = s.cameras[c.id] || {state: 'UNKNOWN', links: [], probabilities: []};
    for (const id of cs.links) (covered[id] = covered[id] || []).push(c.id);
    if (!changed('cam-' + c.id, cs)) continue;
    const K = cams[c.id];
    K.el.setAttribute('class', 'camera ' + cs.state);
    K.label.firstChild.nodeValue = 'C' + shortId(c.id) +
      (cs.state === 'SLEWING' || cs.state === 'DOWN' ? ' ' + cs.state : '');
    let row = $('cam-' + c.id);
    if (!row) {
      row = document.createElement('div');
      row.className = 'cam'; row.id = 'cam-' + c.id;
      row.innerHTML = '<span class="name"></span><span class="st"></span>' +
        '<svg class="bars" width="70" height="22"></svg><span class="ori"></span>';
      box.appendChild(row);
    }
    row.querySelector('.name').textContent = shortId(c.id);
    row.querySelector('.name').title = 'camera ' + c.id;
    const st = row.querySelector('.st');
    st.textContent = cs.state + (cs.state === 'SLEWING' && cs.slew_remaining_s ?
                                 ' ' + cs.slew_remaining_s + ' s' : '');
    st.className = 'st st-' + cs.state;
    const o = cs.orientation === null ? null : c.orientations[cs.orientation];
    row.querySelector('.ori').textContent = o ? o.index + ': ' + o.name : '–';
    row.querySelector('.ori').title = (cs.policy ? cs.policy + ': ' : '') + (o ? o.name : '');
    bars(row.querySelector('.bars'), cs.probabilities, cs.orientation);
  }
  for (const id in links) {
    const on = id in covered, L = links[id];
    const cls = on ? 'cover on' : 'cover', by = on ? covered[id].join(' ') : null;
    if (L.cover.getAttribute('class') !== cls) L.cover.setAttribute('class', cls);
    if (L.cover.getAttribute('data-covered-by') !== by) {
      if (on) L.cover.setAttribute('data-covered-by', by);
      else L.cover.removeAttribute('data-covered-by');
    }
  }
  // closures
  const closedNow = {};
  for (const c of s.closures) if (c.active) closedNow[c.link_id] = true;
  for (const id in links) {
    const cls = id in closedNow ? 'closed on' : 'closed';
    if (links[id].closed.getAttribute('class') !== cls) links[id].closed.setAttribute('class', cls);
  }
  if (changed('closures', s.closures)) $('closures').textContent = s.closures.length ? s.closures.map((c) =>
    c.link_id + ' ' + fmtTime(c.start_s) + '–' + fmtTime(c.end_s) + (c.active ? ' (active)' : '') +
    ' [' + c.source + ']').join('; ') : 'none';
  if (changed('route', s.route)) drawRoute(s.route);
  if (changed('hourly', s.hourly)) drawHourly(s.hourly);
  const lat = s.latency_ms;
  $('latency').textContent = lat.samples ? 'last ' + lat.last + ' ms, median ' + lat.median +
    ' ms (' + lat.samples + ' steps)' : '–';
  const diag = Object.keys(s.diagnostics).map((n) => [n, s.diagnostics[n].level,
                                                        s.diagnostics[n].message]);
  if (!changed('diagnostics', diag)) return;
  const tb = $('diag').querySelector('tbody');
  tb.innerHTML = '';
  for (const name in s.diagnostics) {
    const d = s.diagnostics[name], tr = tb.insertRow();
    tr.insertCell().textContent = name;
    const lv = tr.insertCell(); lv.textContent = d.level; lv.className = 'lv-' + d.level;
    tr.insertCell().textContent = d.message;
  }
}
function showNotice(text) {
  const n = $('notice');
  n.hidden = !text;
  n.textContent = text;
}
function bars(svg, p, chosen) {
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  if (!p || !p.length) return;
  const w = 70 / p.length;
  p.forEach((v, i) => {
    const h = Math.max(1, 20 * (v || 0));
    el('rect', {x: i * w + 1, y: 21 - h, width: w - 2, height: h,
                fill: i === chosen ? '#1b6ee0' : '#9db7d8'}, svg);
    el('title', {}, svg.lastChild).textContent = 'orientation ' + i + ': ' + (100 * (v || 0)).toFixed(0) + ' %';
  });
}
function drawRoute(r) {
  const g = clear('g-route');
  if (!r) { $('route').textContent = 'no route yet'; return; }
  if (!r.reachable) { $('route').textContent = r.origin + ' → ' + r.destination + ': unreachable'; return; }
  const pts = r.nodes.filter((n) => n in nodes).map((n) => nodes[n].join(',')).join(' ');
  el('polyline', {points: pts, class: 'route', 'stroke-width': 7, 'vector-effect': 'non-scaling-stroke'}, g);
  const last = nodes[r.destination];
  if (last) {
    const t = el('text', {x: last[0] + unit * 0.2, y: last[1] + unit * 0.35, 'font-size': unit * 0.22,
                          'stroke-width': unit * 0.04, fill: '#7a1fa8'}, g);
    t.textContent = 'ETA ' + (r.eta_s === null ? '–' : (r.eta_s / 60).toFixed(1) + ' min');
  }
  $('route').textContent = r.origin + ' → ' + r.destination + ' via ' + r.nodes.join(' ') +
    ', ETA ' + (r.eta_s === null ? '–' : (r.eta_s / 60).toFixed(1) + ' min') + ' (step ' + r.step + ')';
}
function drawHourly(rows) {
  const svg = $('hourly');
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  $('hourly-note').textContent = rows.length ? 'blue ObsMAPE, orange FusionMAPE [%] by hour' :
    'needs ground truth (simulation)';
  if (!rows.length) return;
  const top = Math.max(0.1, ...rows.map((r) => Math.max(r.obs_mape, r.fusion_mape)));
  const h0 = rows[0].hour, h1 = Math.max(h0 + 1, rows[rows.length - 1].hour);
  const X = (h) => 30 + 260 * (h - h0) / (h1 - h0), Y = (v) => 105 - 95 * v / top;
  el('line', {x1: 30, y1: 105, x2: 290, y2: 105, stroke: '#999'}, svg);
  el('text', {x: 2, y: 14, 'font-size': 10}, svg).textContent = (100 * top).toFixed(0) + '%';
  el('text', {x: 2, y: 108, 'font-size': 10}, svg).textContent = '0';
  el('text', {x: 30, y: 118, 'font-size': 10}, svg).textContent = h0 + ' h';
  el('text', {x: 262, y: 118, 'font-size': 10}, svg).textContent = h1 + ' h';
  for (const [key, col] of [['obs_mape', '#1b6ee0'], ['fusion_mape', '#f08c00']]) {
    el('polyline', {points: rows.map((r) => X(r.hour) + ',' + Y(r[key])).join(' '), fill: 'none',
                    stroke: col, 'stroke-width': 2}, svg);
    for (const r of rows) {
      el('circle', {cx: X(r.hour), cy: Y(r[key]), r: 2.5, fill: col}, svg);
      el('title', {}, svg.lastChild).textContent = r.hour + ' h: ' + (100 * r[key]).toFixed(1) + ' %';
    }
  }
}

// -- the connection: server-sent events, reopened when it closes or goes silent ---------------
let es = null, lastEvent = 0;
function connect() {
  if (es) es.close();
  ttcx.opens += 1;
  es = new EventSource('api/events');
  const heard = () => { lastEvent = Date.now(); ttcx.events += 1; setConn(true); };
  es.addEventListener('network', (e) => { heard(); drawNetwork(JSON.parse(e.data)); });
  es.addEventListener('state', (e) => { heard(); update(JSON.parse(e.data)); });
  es.addEventListener('ping', heard);
  es.onerror = () => {
    setConn(false);
    if (es.readyState === EventSource.CLOSED) setTimeout(connect, 1000);
  };
}
function setConn(ok) {
  const c = $('conn');
  c.textContent = ok ? 'live' : 'connection lost: reconnecting…';
  c.className = ok ? 'ok' : 'bad';
  ttcx.connected = ok;
}
setInterval(() => {  // a connection silent past two pings is reopened
  if (lastEvent && Date.now() - lastEvent > 35000) { lastEvent = Date.now(); connect(); }
}, 5000);

// -- the operator's actions (the server checks the token on every request) -----------------
async function act(path, body) {
  const r = await fetch(path, {method: 'POST', body: JSON.stringify(body),
    headers: {'Content-Type': 'application/json', 'Authorization': 'Bearer ' + $('op-token').value}});
  let j = {};
  try { j = await r.json(); } catch (e) { j = {error: 'no JSON reply'}; }
  $('op-result').textContent = r.status + ': ' + (j.error || j.message || (j.accepted ? 'accepted' : ''));
  return {status: r.status, body: j};
}
ttcx.act = act;
$('op-tilt').onsubmit = (e) => {
  e.preventDefault();
  act('api/tilt', {camera_id: $('op-cam').value, orientation: Number($('op-ori').value)});
};
$('op-close').onsubmit = (e) => {
  e.preventDefault();
  act('api/incident', {link_id: $('op-link').value, duration_s: 60 * Number($('op-dur').value)});
};
connect();
