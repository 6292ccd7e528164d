// Book a Robot: show only the fields of the chosen task type.
'use strict';
(function () {
  const kind = document.getElementById('kind');
  if (!kind) return;
  function update() {
    document.querySelectorAll('label.field').forEach(function (l) {
      const kinds = (l.dataset.kinds || '').split(' ');
      l.hidden = kinds.indexOf(kind.value) < 0;
    });
  }
  kind.addEventListener('change', update);
  // Picking a time selects its "when" option.
  [['at_time', 'when-at'], ['window_start', 'when-window'], ['window_end', 'when-window']].forEach(function (p) {
    const sel = document.getElementById(p[0]);
    if (sel) sel.addEventListener('change', function () { document.getElementById(p[1]).checked = true; });
  });
  update();
})();
