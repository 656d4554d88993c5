"""The page's own small script: hotkeys whatever control has the focus, and a click on the
log's timeline seeks there.

viser's keyboard shortcuts (``gui.add_command(..., hotkey=...)``) ignore a key pressed while
an ``<input>`` has the focus, so after a click on a checkbox or a dropdown R did nothing
until the 3D view was clicked. The script (installed once per page, by an HTML element of
the panel: an image that fails to load runs its ``onerror``) catches such a key first, in
the window's capture phase, and hands it to the page body instead, where the shortcuts
listen. It leaves alone a key typed into a text or number box (typing there is typing), a
key with Ctrl / Alt / Meta, and the keys controls use themselves (Space, Enter, arrows:
they are not one printable character, or are Space). A dropdown's box counts as typing only
while its list is open (a closed one has a chosen option, nothing typed).

The timeline (:func:`app.live.display.timeline_svg`) carries its span and track in data
attributes; a click on it writes the time under the pointer into the *Go to time (s)*
box, as typed, so that the server gets an ordinary, checked GUI update of that box
(:data:`app.live.controls.LOG_TIME`). Nothing else reaches the server.
"""

from __future__ import annotations

import html

__all__ = ["GO_TO_TIME", "page_script_html"]

GO_TO_TIME = "Go to time (s)"
"""The box a timeline click writes into (its label: the script finds it by it)."""

_JS = r"""
(function () {
  if (window.__tcPage) return;
  window.__tcPage = true;
  var TEXT = ['text', 'number', 'search', 'email', 'password', 'url', 'tel', ''];
  function typing(e) {
    if (!e || !e.tagName) return false;
    if (e.isContentEditable) return true;
    if (e.tagName === 'TEXTAREA') return !e.readOnly;
    if (e.tagName !== 'INPUT') return false;
    if (e.getAttribute('role') === 'combobox') return e.getAttribute('aria-expanded') === 'true';
    var type = (e.getAttribute('type') || '').toLowerCase();
    return TEXT.indexOf(type) >= 0 && !e.readOnly && !e.disabled;
  }
  window.addEventListener('keydown', function (ev) {
    var t = ev.target;
    if (!ev.isTrusted || !(t instanceof HTMLElement)) return;
    if (['INPUT', 'SELECT', 'TEXTAREA'].indexOf(t.tagName) < 0 || typing(t)) return;
    if (ev.ctrlKey || ev.metaKey || ev.altKey || ev.key.length !== 1 || ev.key === ' ') return;
    ev.stopImmediatePropagation();
    ev.preventDefault();
    t.blur();
    document.body.dispatchEvent(new KeyboardEvent('keydown', {
      key: ev.key, code: ev.code, keyCode: ev.keyCode, which: ev.which,
      shiftKey: ev.shiftKey, bubbles: true, cancelable: true}));
  }, true);
  document.addEventListener('click', function (ev) {
    var svg = ev.target && ev.target.closest ? ev.target.closest('svg[data-tc-t0]') : null;
    if (!svg) return;
    var r = svg.getBoundingClientRect(), vb = svg.viewBox.baseVal;
    var x = (ev.clientX - r.left) * vb.width / r.width;
    var d = svg.dataset, t0 = +d.tcT0, t1 = +d.tcT1;
    var f = Math.min(1, Math.max(0, (x - +d.tcLx) / +d.tcPw));
    var labels = document.querySelectorAll('label');
    for (var i = 0; i < labels.length; i++) {
      if (labels[i].textContent.trim() !== d.tcInput) continue;
      var row = labels[i].closest('.mantine-Flex-root');
      var box = row ? row.querySelector('input') : null;
      if (!box || box.disabled) return;
      box.focus();
      box.select();
      document.execCommand('insertText', false, (t0 + f * (t1 - t0)).toFixed(4));
      box.blur();
      return;
    }
  }, true);
})();
"""


def page_script_html() -> str:
    """The HTML element that installs the page's script (:mod:`app.live.pagejs`), hidden."""
    js = " ".join(line.strip() for line in _JS.strip().splitlines())
    return (f'<img src="data:," alt="" style="display:none" '
            f'onerror="{html.escape(js, quote=True)}">')
