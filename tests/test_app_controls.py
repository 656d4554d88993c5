"""The control table is the one source: a control added to it alone is validated (the
server's gate and the session), shown (the panel's settings folder) and applied (the setting
reaches the estimator's options); every key set is the table's."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

REPO = Path(__file__).resolve().parent.parent

# One new control for an estimator option the panel does not offer: its registration is the
# only change. Settings gets its field when app.live.records is imported, so it runs in a
# fresh interpreter, registered before anything else of the app is imported.
ADD_ONE = r"""
import json
from app.live import controls as C

C.register(C.Control(
    "ambiguity_distance", "Ambiguity distance (m)", C.SLIDER, 0.005, 0.1, 0.005,
    group=C.ESTIMATOR_GROUP, setting=True, default=0.02, option="ambiguity_distance",
    synced=True, hint="Rivals closer than this are one place"))

from viser import _messages
from app.live.records import Settings
from app.live.server import ContactApp
from app.live.session import Session

out = {"default": Settings().ambiguity_distance}
s = Session("lwr7", snr_db=None)
out["problems"] = s.apply({"ambiguity_distance": 0.05})
out["options"] = s.current.frame(s.settings, 0.0).options.ambiguity_distance
out["clamped"] = [s.apply({"ambiguity_distance": 5.0}), s.settings.ambiguity_distance]
out["refused"] = [s.apply({"ambiguity_distance": "far"}), s.settings.ambiguity_distance]
app = ContactApp("lwr7", port=0, snr_db=None)
try:
    b = app.shared()
    h = b.panel.settings_handles["ambiguity_distance"]
    out["shown"] = [h.label, h.value, h.min, h.max, h.disabled]
    bad = _messages.GuiUpdateMessage(h._impl.uuid, {"value": "far"})
    big = _messages.GuiUpdateMessage(h._impl.uuid, {"value": 0.5})
    out["gate"] = [app.gate.admit(0, bad, loud=False), app.gate.admit(0, big, loud=False),
                   big.updates["value"]]
    b.inputs.put("ambiguity_distance", 0.07)
    app.step()
    view = b.last_view
    est = b.session.pipeline.cache.get(b.session.current.frame(view.controls.settings,
                                                                0.0).options)
    out["applied"] = [view.controls.settings.ambiguity_distance, est.options.ambiguity_distance,
                      h.value]
finally:
    app.close()
print("RESULT " + json.dumps(out))
"""


@pytest.mark.slow
def test_one_control_added_through_the_table_alone_is_validated_shown_and_applied():
    r = subprocess.run([sys.executable, "-c", ADD_ONE], cwd=REPO, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    line = next(x for x in r.stdout.splitlines() if x.startswith("RESULT "))
    out = json.loads(line[len("RESULT "):])
    assert out["default"] == 0.02  # Settings has the field, the control's default
    assert out["problems"] == [] and out["options"] == 0.05  # applied: the estimator's option
    assert out["clamped"] == [[], 0.1]  # the control's range, checked by its own check
    problems, kept = out["refused"]
    assert kept == 0.1 and problems == [
        "Ambiguity distance (m): expected a number, got 'far' (str)"]
    assert out["shown"] == ["Ambiguity distance (m)", 0.02, 0.005, 0.1, False]
    assert out["gate"] == [False, True, 0.1]  # the gate refuses, and clamps, by the table
    assert out["applied"] == [0.07, 0.07, 0.07]


def test_every_key_set_is_the_tables():
    from app.live import controls as C
    from app.live import modes, server
    from app.live.records import Settings

    settings = [c.key for c in C.TABLE if c.setting]
    assert list(Settings.__dataclass_fields__) == settings
    assert modes.SETTINGS_KEYS == frozenset(k for k in settings if k != C.LANDSCAPE.key)
    assert modes.CONTACT_KEYS == C.keys_of(C.CONTACT_GROUP)
    assert modes.POSE_KEYS == {C.JOINT_KEY, C.RANDOM_POSE.key}
    assert server._SELF_SYNCED == frozenset(c.key for c in C.TABLE if c.synced)
    assert set(C.option_fields()) == {"method", "force_model", "direct_maxeval"}
