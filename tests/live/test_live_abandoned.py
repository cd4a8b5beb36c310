"""A request the app was told had failed (its deadline passed) sends nothing more: a parameter
set whose node answered the first rounds late must not be sent after the app gave up (the
node would change behind the app's back); the timeout message of a set says a change already
sent may still take effect."""
import pytest

from csad_metrics import live_core as core

pytestmark = pytest.mark.ros


def test_an_abandoned_part_sends_nothing_more(ros):
    import rclpy
    from rclpy.task import Future
    from csad_metrics.live import Gateway

    node = rclpy.create_node("live_abandoned")
    try:
        gw = Gateway(node, own_names=(), timeout_s=0.05, report=lambda errors: None)
        first = Future()
        progressed = []

        def part():
            res, = yield [first]            # e.g. the list/describe round, answered late
            progressed.append(res)          # e.g. would send SetParameters now
            return [], []

        job = core.Job("set", [("/csad/controller", [("law", "npnv")])])
        gw._part(job, "/csad/controller", part())
        job.all_started()
        parts, errors = job.wait(0.05)      # the app's deadline passes first
        assert parts == {} and errors
        assert "may still take effect" in errors[0]
        first.set_result("late answer")     # the node answers after the deadline
        assert progressed == []
    finally:
        node.destroy_node()


def test_a_part_answered_in_time_runs_to_its_end(ros):
    import rclpy
    from rclpy.task import Future
    from csad_metrics.live import Gateway

    node = rclpy.create_node("live_in_time")
    try:
        gw = Gateway(node, own_names=(), timeout_s=1.0, report=lambda errors: None)
        first = Future()

        def part():
            res, = yield [first]
            return [res], []

        job = core.Job("get", ["/csad/controller"])
        gw._part(job, "/csad/controller", part())
        job.all_started()
        first.set_result("value")
        parts, errors = job.wait(1.0)
        assert parts == {"/csad/controller": ["value"]} and errors == []
    finally:
        node.destroy_node()
