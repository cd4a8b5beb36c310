"""The controller's configuration: every choice and range is checked in one place, the config
(``param(...)`` choices and ranges, applied by csad_model.config.build and by the node's
parameter sets); the core relies on it (issue 16: "validation once")."""
import dataclasses

import pytest

from csad_control.config import ATTAINED_SOURCES, HANDLINGS, LAWS, ControlConfig
from csad_model.config import ConfigError, build, flat_specs

pytestmark = pytest.mark.core


def test_law_and_handling_are_refused_by_their_choices_with_the_reason():
    with pytest.raises(ConfigError, match="unknown law 'l2'; expected one of npnv, nplv, l1, ii"):
        build(ControlConfig, {"law": "l2"})
    with pytest.raises(ConfigError, match="unknown handling 'mrs\\+gc'; expected one of "
                                          "none, mrs, cg, mrs\\+cg"):
        build(ControlConfig, {"handling": "mrs+gc"})


def test_a_config_built_directly_refuses_an_unknown_law_or_handling():
    """``ControlConfig(law="l2")`` (not through build, e.g. a script or a test) is refused with
    the same reason as the parameter path, and so is ``dataclasses.replace``; the core never
    sees an unknown law."""
    from csad_control.core import Controller
    with pytest.raises(ConfigError, match="unknown law 'l2'; expected one of npnv, nplv, l1, ii"):
        Controller(ControlConfig(law="l2"))
    with pytest.raises(ConfigError, match="unknown handling 'gc'"):
        ControlConfig(handling="gc")
    with pytest.raises(ConfigError, match="unknown law 'L1'"):
        dataclasses.replace(ControlConfig(), law="L1")
    with pytest.raises(ConfigError, match="expected a string"):
        ControlConfig(law=1)
    for law in LAWS:
        for handling in HANDLINGS:
            cfg = ControlConfig(law=law, handling=handling)
            assert (cfg.law, cfg.handling) == (law, handling)


def test_the_choices_are_the_one_list_of_laws_handlings_and_sources():
    """The spec's choices are the module's tuples (what the core dispatches on), so there is
    no second list to keep in step."""
    specs = dict(flat_specs(ControlConfig))
    assert specs["law"].choices == LAWS
    assert specs["handling"].choices == HANDLINGS
    assert specs["attained.source"].choices == ATTAINED_SOURCES == ("applied", "topic")


def test_no_cross_field_check_repeats_the_choices():
    """ControlConfig has no validate() of its own: no cross-field check repeats the choices
    (its __post_init__ applies the fields' own specs, for a config built directly; IIGains
    keeps its cross-field check of phi_ratio, which no single field can do)."""
    assert not hasattr(ControlConfig, "validate")
    cfg = build(ControlConfig, {"law": "ii", "handling": "mrs+cg", "attained.source": "topic"})
    assert (cfg.law, cfg.handling, cfg.attained.source) == ("ii", "mrs+cg", "topic")
    assert dataclasses.is_dataclass(cfg) and cfg.uses_mrs and cfg.uses_cg


def test_attained_source_defaults_to_the_applied_force():
    assert ControlConfig().attained.source == "applied"
    with pytest.raises(ConfigError, match="unknown source 'allocator'"):
        build(ControlConfig, {"attained.source": "allocator"})


def test_every_gain_and_limit_has_a_physical_upper_bound():
    """Issue 10.6: 1e300 was accepted for gains and saturation limits."""
    from csad_control.config import ControlConfig
    from csad_model.config import ConfigError, build, flat_specs
    numeric = [(n, s) for n, s in flat_specs(ControlConfig) if s.kind in ("float", "floats")]
    assert len(numeric) > 20
    for name, spec in numeric:
        assert spec.hi is not None and spec.hi < 1e6, name
        value = [1e300] * spec.length if spec.kind == "floats" else 1e300
        with pytest.raises(ConfigError, match=f"{name}.*expected <= "):
            build(ControlConfig, {name: value})
