// Live robots: draws each robot on the floor map (position, heading, planned path, trail) and
// fills the robots table, from /api/robots and then the server-sent events of /api/events.
// Everything is written with textContent / setAttribute: no server text becomes markup.
'use strict';
(function () {
  const NS = 'http://www.w3.org/2000/svg';
  const svg = document.getElementById('map');
  const overlay = svg ? svg.querySelector('#overlay') : null;
  const floor = svg ? Number(svg.dataset.floor) : null;
  const flip = svg ? Number(svg.dataset.flip) : 0;
  const tbody = document.querySelector('#robots tbody');
  const live = document.getElementById('live-status');
  // Each robot's onboard screen, when the monitor lists them.
  const screens = {};
  document.querySelectorAll('#onboard-links li').forEach(function (li) { screens[li.dataset.robot] = li.dataset.url; });
  const withScreens = document.getElementById('onboard-links') !== null;

  function node(tag, attrs, parent) {
    const n = document.createElementNS(NS, tag);
    Object.keys(attrs).forEach(function (k) { n.setAttribute(k, attrs[k]); });
    parent.appendChild(n);
    return n;
  }
  function points(list) {
    return (list || []).map(function (p) { return p[0] + ',' + (flip - p[1]); }).join(' ');
  }

  function drawOnMap(view) {
    const s = view.state;
    let g = null;
    overlay.querySelectorAll('g.robot').forEach(function (x) { if (x.dataset.robot === s.robot) g = x; });
    if (!g) {
      g = node('g', { class: 'robot' }, overlay);
      g.dataset.robot = s.robot;
      g.id = 'robot-' + s.robot;
      node('polyline', { class: 'robot-trail' }, g);
      node('polyline', { class: 'robot-path' }, g);
      node('circle', { class: 'robot-body', r: '0.5' }, g);
      node('line', { class: 'robot-heading' }, g);
      node('text', { class: 'robot-label' }, g).textContent = s.robot;
    }
    const onFloor = s.floor === floor;
    g.setAttribute('visibility', onFloor ? 'visible' : 'hidden');
    const x = s.pose.x, y = flip - s.pose.y, th = s.pose.theta;
    g.querySelector('.robot-trail').setAttribute('points', points(view.trail));
    g.querySelector('.robot-path').setAttribute('points', points(s.path));
    const body = g.querySelector('.robot-body');
    body.setAttribute('cx', x);
    body.setAttribute('cy', y);
    const h = g.querySelector('.robot-heading');
    h.setAttribute('x1', x);
    h.setAttribute('y1', y);
    h.setAttribute('x2', x + 0.9 * Math.cos(th));
    h.setAttribute('y2', y - 0.9 * Math.sin(th));
    const label = g.querySelector('.robot-label');
    label.setAttribute('x', x + 0.6);
    label.setAttribute('y', y - 0.6);
    g.dataset.x = s.pose.x;
    g.dataset.y = s.pose.y;
  }

  function drawRow(view) {
    const s = view.state;
    let tr = document.getElementById('row-' + s.robot);
    if (!tr) {
      tr = document.createElement('tr');
      tr.id = 'row-' + s.robot;
      const n = withScreens ? 8 : 7;
      for (let i = 0; i < n; i++) tr.appendChild(document.createElement('td'));
      const url = (screens[s.robot] || '').split('{host}').join(location.hostname);
      if (withScreens && url && /^https?:\/\//.test(url)) {
        const a = document.createElement('a');
        a.href = url;
        a.target = '_blank';
        a.rel = 'noopener';
        a.textContent = 'onboard screen';
        tr.cells[7].appendChild(a);
      }
      tbody.appendChild(tr);
    }
    const cells = [
      s.robot,
      String(s.floor),
      s.status,
      Math.round(s.battery * 100) + '%',
      s.booking_id == null ? '—' : '#' + s.booking_id,
      s.step || '',
      s.progress || '',
    ];
    cells.forEach(function (t, i) { tr.cells[i].textContent = t; });
    tr.cells[4].className = 'task';
    tr.cells[6].className = 'progress';
  }

  function draw(view) {
    if (overlay) drawOnMap(view);
    if (tbody) drawRow(view);
  }

  function booking(b) {
    const row = document.getElementById('booking-' + b.id);
    if (row) {
      const st = row.querySelector('.status');
      if (st) st.textContent = b.status;
    }
  }

  fetch('/api/robots', { credentials: 'same-origin' })
    .then(function (r) { return r.json(); })
    .then(function (b) { (b.robots || []).forEach(draw); })
    .catch(function () {});
  const es = new EventSource('/api/events');
  es.addEventListener('robot', function (e) { draw(JSON.parse(e.data)); });
  es.addEventListener('booking', function (e) { booking(JSON.parse(e.data)); });
  es.onopen = function () { if (live) live.textContent = 'connected'; };
  es.onerror = function () { if (live) live.textContent = 'reconnecting…'; };
})();
