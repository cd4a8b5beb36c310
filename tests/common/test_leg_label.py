"""The target's leg label (docs/CONTRACT.md: ``leg:<k>``, ``leg:<k>:done``), parsed once for
the typed and the raw decoders."""
import pytest

pytestmark = pytest.mark.ros       # csad_common.msgs imports the message types


@pytest.mark.parametrize("label, expected", [
    ("leg:0", (0, False)), ("leg:3", (3, False)), ("leg:4:done", (4, True)),
    ("leg:2:other", (2, False)), ("leg:x", (0, False)), ("leg:", (0, False)),
    ("", (0, False)), ("corner", (0, False)), ("leg:7:done:extra", (7, True)),
])
def test_leg_label(label, expected):
    from csad_common.msgs import leg_label
    assert leg_label(label) == expected
