"""A profile may carry node-level ``node.*`` settings for a node (the node declares and
validates them itself): the cores' configurations, the pipeline's check and the twin take the
rest, and still refuse an unknown core key."""
import pytest
import yaml

from csad_bringup import pipeline, twin
from csad_bringup.profiles import load_profile, profile_path
from csad_common.paramfile import core_parameters
from csad_model.config import ConfigError

pytestmark = pytest.mark.core


def _profile(tmp_path, edit):
    doc = yaml.safe_load(profile_path("lab2").read_text())
    edit(doc)
    out = tmp_path / "lab2_node_keys.yaml"
    out.write_text(yaml.safe_dump(doc))
    return out


def test_core_parameters_drops_node_keys_only():
    values = {"node.per_thruster_topics": True, "node": {"x": 1}, "nodes": 3, "weights": [1]}
    assert core_parameters(values) == {"nodes": 3, "weights": [1]}


def test_node_keys_in_a_profile_pass_the_cores(tmp_path):
    def edit(doc):
        doc["/**/allocator"]["ros__parameters"]["node"] = {"per_thruster_topics": True}
        doc["/**/plant"]["ros__parameters"]["node"] = {"clock_period_s": 0.05}
    path = _profile(tmp_path, edit)
    prof = load_profile(str(path))
    assert prof.plant.thrusters.model == "six"
    assert pipeline.check(str(path)).six
    assert twin.allocator_config(path) == twin.allocator_config(profile_path("lab2"))


def test_an_unknown_core_key_is_still_refused(tmp_path):
    def edit(doc):
        doc["/**/allocator"]["ros__parameters"]["no_such_key"] = 1.0
    path = _profile(tmp_path, edit)
    with pytest.raises(ConfigError, match="no_such_key"):
        pipeline.check(str(path))
