"""The plant and the twin with CSAD's six thrusters (plant thrusters.model six; the thesis
simulator keeps the generalized force). Profile: tests/thrusters/lab2_six.yaml."""
from pathlib import Path

import pytest

SIX = str(Path(__file__).with_name("lab2_six.yaml"))


@pytest.mark.core
def test_thesis_sim_keeps_the_generalized_force_and_six_thrusters_mean_an_allocator():
    """Table 3.3 stays comparable (thesis_sim: the generalized force); a profile whose plant
    has six thrusters gets the allocator in its graph, one without does not."""
    from csad_bringup.pipeline import describe
    from csad_bringup.profiles import available, load_profile
    assert load_profile("thesis_sim").plant.thrusters.model == "generalized"
    for name in [*available(), SIX]:
        six = load_profile(name).plant.thrusters.model == "six"
        pipe = describe(name)
        assert pipe.six == six and ("allocator" in pipe.names) == six, name
    assert describe(SIX).six


@pytest.mark.core
def test_six_thruster_plant_refuses_the_other_kind_of_command():
    from dataclasses import replace
    from csad_plant.config import PlantConfig, ThrusterConfig
    from csad_plant.core import Plant
    six = Plant(replace(PlantConfig(), thrusters=replace(ThrusterConfig(), model="six")))
    with pytest.raises(ValueError, match="per-thruster commands"):
        six.command((1.0, 0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="refused"):
        six.command_thrusters([float("nan")] + [0.0] * 5, [0.0] * 6, 0.0)
    gen = Plant(PlantConfig())
    with pytest.raises(ValueError, match="need thrusters.model six"):
        gen.command_thrusters([0.0] * 6, [0.0] * 6, 0.0)


@pytest.mark.core
def test_six_thruster_plant_times_out_to_zero_thrust():
    from dataclasses import replace
    from csad_plant.config import PlantConfig, ThrusterConfig
    from csad_plant.core import Plant
    p = Plant(replace(PlantConfig(), thrusters=replace(ThrusterConfig(), model="six",
                                                       timeout_s=0.5)))
    p.command_thrusters([1.0] * 6, [0.0] * 6, 0.0)
    for _ in range(40):
        p.advance()
    assert max(p.thruster_out.thrust_n) > 0.5
    for _ in range(200):
        p.advance()
    assert p.timed_out and max(abs(f) for f in p.thruster_out.thrust_n) == 0.0


def _grab():
    parts = {}

    def hook(k, ps):
        parts.update(ps)
    return parts, {0: hook}


@pytest.mark.system
def test_twin_with_six_thrusters_completes_the_4_corner_test():
    from csad_bringup import twin
    parts, hooks = _grab()
    r = twin.run(SIX, log=False, hooks=hooks)
    assert r.completed
    out = parts["plant"].thruster_out
    assert out is not None and len(out.thrust_n) == 6


@pytest.mark.system
def test_lost_bow_thruster_mid_leg_reconfigured_still_completes():
    """Thruster 1 (bow centre) lost for good at t = 80 s, in leg 2: the allocator leaves it out
    (its command is zero from then on) and the test completes."""
    from csad_bringup import twin
    parts, hooks = _grab()
    r = twin.run(SIX, log=True, hooks=hooks,
                 overrides={"plant": {"azimuths.failures.scripted": [1, 1, 80.0, 0.0, 0.0]}})
    assert r.completed
    legs_at_80 = r.log[r.log[:, 0] >= 80.0][0, 25]
    assert legs_at_80 == 1                                   # the failure came mid-leg 2
    plant = parts["plant"]
    assert [f.kind for f in plant.thruster_out.active] == ["lost"]
    assert plant.azimuths.cmd_thrust[0] == 0.0               # reconfigured: not commanded
    assert any(abs(c) > 0.0 for c in plant.azimuths.cmd_thrust[1:])
