// Telepresence controls, for the user whose slot is under way: drive and pan/tilt buttons, a
// click on the camera image turns the robot toward that point, a click on the map sends the
// robot there, and the text box makes the robot speak. The robot's own obstacle avoidance
// stays on whatever is sent.
'use strict';
(function () {
  const root = document.querySelector('.telepresence');
  if (!root || root.dataset.drive !== 'true') return;
  const robot = root.dataset.robot;
  const csrf = document.querySelector('meta[name="csrf-token"]').content;
  const status = document.getElementById('tele-status');
  const img = document.getElementById('camera');
  const svg = document.getElementById('map');
  const HFOV = 1.05; // the camera's horizontal field of view, rad (about 60°)
  let pan = 0, tilt = 0;

  function send(cmd) {
    return fetch('/api/robots/' + encodeURIComponent(robot) + '/teleop', {
      method: 'POST',
      credentials: 'same-origin',
      headers: { 'Content-Type': 'application/json', 'X-CSRF-Token': csrf },
      body: JSON.stringify(cmd),
    }).then(function (r) {
      return r.json().then(function (b) {
        status.textContent = r.ok ? 'sent: ' + cmd.command : (b.detail || 'refused');
      });
    }).catch(function () { status.textContent = 'not sent: the server did not answer'; });
  }
  function drive(vx, omega) { return send({ command: 'drive', twist: { vx: vx, vy: 0, omega: omega } }); }
  function camera() { return send({ command: 'camera', pan: pan, tilt: tilt }); }
  const clamp = function (v, lo, hi) { return Math.max(lo, Math.min(hi, v)); };

  const actions = {
    forward: function () { drive(0.4, 0); },
    back: function () { drive(-0.3, 0); },
    left: function () { drive(0, 0.6); },
    right: function () { drive(0, -0.6); },
    stop: function () { drive(0, 0); },
    'pan-left': function () { pan = clamp(pan + 0.2, -3.1, 3.1); camera(); },
    'pan-right': function () { pan = clamp(pan - 0.2, -3.1, 3.1); camera(); },
    'tilt-up': function () { tilt = clamp(tilt + 0.1, -1.5, 1.5); camera(); },
    'tilt-down': function () { tilt = clamp(tilt - 0.1, -1.5, 1.5); camera(); },
    release: function () { send({ command: 'release' }); },
  };
  document.querySelectorAll('button.tele').forEach(function (b) {
    b.addEventListener('click', function () { actions[b.dataset.cmd](); });
  });

  // A click on the image turns the robot toward it: the angle off the image's centre, as a
  // turn rate held for about a second.
  img.addEventListener('click', function (e) {
    const r = img.getBoundingClientRect();
    const off = (e.clientX - r.left) / r.width - 0.5;
    drive(0, clamp(-off * HFOV, -2, 2));
  });

  // The camera image, refreshed as fast as it arrives (at most 4 per second).
  function refresh() {
    img.src = '/api/robots/' + encodeURIComponent(robot) + '/camera?pan=' + pan + '&tilt=' + tilt + '&t=' + Date.now();
  }
  img.addEventListener('load', function () { setTimeout(refresh, 250); });
  img.addEventListener('error', function () { setTimeout(refresh, 1000); });

  document.getElementById('say').addEventListener('submit', function (e) {
    e.preventDefault();
    const t = document.getElementById('say-text');
    if (t.value.trim()) send({ command: 'say', text: t.value }).then(function () { t.value = ''; });
  });

  if (svg) {
    const flip = Number(svg.dataset.flip);
    const floor = Number(svg.dataset.floor);
    svg.addEventListener('click', function (e) {
      const pt = svg.createSVGPoint();
      pt.x = e.clientX;
      pt.y = e.clientY;
      const p = pt.matrixTransform(svg.getScreenCTM().inverse());
      send({ command: 'go_to', floor: floor, x: p.x, y: flip - p.y });
    });
  }
})();

// What the depth camera sees, as dots on the map (polled twice a second).
(function () {
  const root = document.querySelector('.telepresence');
  const svg = document.getElementById('map');
  if (!root || !svg) return;
  const NS = 'http://www.w3.org/2000/svg';
  const flip = Number(svg.dataset.flip);
  const floor = Number(svg.dataset.floor);
  const layer = document.createElementNS(NS, 'g');
  layer.setAttribute('id', 'obstacles');
  svg.querySelector('#overlay').appendChild(layer);
  function draw(o) {
    while (layer.firstChild) layer.removeChild(layer.firstChild);
    if (!o || o.floor !== floor) return;
    o.points.forEach(function (p) {
      const c = document.createElementNS(NS, 'circle');
      c.setAttribute('class', 'obstacle');
      c.setAttribute('r', '0.12');
      c.setAttribute('cx', p[0]);
      c.setAttribute('cy', flip - p[1]);
      layer.appendChild(c);
    });
  }
  function poll() {
    fetch('/api/robots/' + encodeURIComponent(root.dataset.robot) + '/obstacles', { credentials: 'same-origin' })
      .then(function (r) { return r.ok ? r.json() : null; })
      .then(draw)
      .catch(function () {})
      .then(function () { setTimeout(poll, 500); });
  }
  poll();
})();
