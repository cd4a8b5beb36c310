"""The controller's pairing of an estimate with a target: in lockstep the same stamp only (the
twin's pairing); in real time the newest target at or before the estimate, at most
node.max_target_age_s older (guidance off the critical path), else the estimate waits for its
own target, counted. An estimate that is never answered (a newer one answered first, or
pushed out of the full pending queue) and a target pushed out unused are counted and reported
at WARN. The callbacks are called directly with messages (deterministic)."""
import pytest

from csad_common import diagnostics as dg
from csad_common.msgs import ns_to_stamp, odom_msg, stamp_to_ns, target_msg

pytestmark = pytest.mark.ros

ZERO = (0.0, 0.0, 0.0)
MS = 1_000_000


def test_pick_target_is_the_newest_not_after_the_estimate_within_the_age():
    from csad_control.node import pick_target
    assert pick_target([], 100, 50) is None
    assert pick_target([40, 90, 120], 100, 50) == 90          # 120 is after the estimate
    assert pick_target([90, 40], 100, 50) == 90                # arrival order does not matter
    assert pick_target([100, 90], 100, 50) == 100              # its own first
    assert pick_target([40], 100, 50) is None                  # 60 older than the limit
    assert pick_target([50], 100, 50) == 50                    # exactly the limit: taken
    assert pick_target([90], 100, 0) is None                   # 0: only its own


def _node(**params):
    from rclpy.parameter import Parameter
    from csad_control.node import ControllerNode
    return ControllerNode(parameter_overrides=[Parameter(k, value=v)
                                               for k, v in params.items()])


def _capture(node):
    sent = []
    node.pub_tau.publish = lambda m: sent.append(stamp_to_ns(m.header.stamp))
    return sent


def _target(node, ns, x=0.0):
    node._on_target(target_msg((x, 0.0, 0.0), ZERO, ZERO, ns_to_stamp(ns)))


def _estimate(node, ns):
    node._on_estimate(odom_msg((0.1, 0.0, 0.0), ZERO, ns_to_stamp(ns)))


def test_real_time_answers_an_estimate_with_the_previous_target(ros):
    node = _node(law="npnv", handling="none")
    try:
        assert not node.lockstep
        sent = _capture(node)
        t0 = node.get_clock().now().nanoseconds
        # the start: the first estimate before any target waits for its own (not counted)
        _estimate(node, t0)
        assert sent == [] and node.counts["target_waits"] == 0
        _target(node, t0)
        assert sent == [t0]
        # from then on an estimate is answered on arrival with the target of the sample
        # before; its own target, arriving after, answers nothing more
        for k in range(1, 6):
            _estimate(node, t0 + 10 * k * MS)
            assert sent[-1] == t0 + 10 * k * MS and len(sent) == k + 1
            _target(node, t0 + 10 * k * MS)
            assert len(sent) == k + 1
        assert node.counts["answers"] == 6
        assert node.counts["answers_older_target"] == 5
        assert abs(node.target_age_max_s - 0.010) < 1e-12
        # the target of the estimate's own stamp is used when it came first
        _target(node, t0 + 60 * MS)
        _estimate(node, t0 + 60 * MS)
        assert sent[-1] == t0 + 60 * MS and node.counts["answers_older_target"] == 5
        # guidance silent beyond node.max_target_age_s (0.05 s): the estimate waits, counted
        _estimate(node, t0 + 120 * MS)
        assert sent[-1] == t0 + 60 * MS and node.counts["target_waits"] == 1
        _target(node, t0 + 120 * MS)                    # its own target: answered now
        assert sent[-1] == t0 + 120 * MS
        assert node.counts["answers"] == 8 and node.counts["target_waits"] == 1
        # the report says it once, at WARN
        diags = []
        node.pub_diag.publish = diags.append
        node._diagnostics()
        node._diagnostics()
        assert "found no target within node.max_target_age_s" in diags[0].status[0].message
        assert diags[0].status[0].level == dg.WARN
        assert "found no target" not in diags[1].status[0].message
        assert diags[1].status[0].level == dg.OK
        assert dg.values_of(diags[1].status[0])["target_waits"] == "1"
        # a target after the estimate is never used for it
        _target(node, t0 + 140 * MS)
        _estimate(node, t0 + 130 * MS)
        assert sent[-1] == t0 + 130 * MS              # with 120, not 140
        assert node.counts["answers_older_target"] == 6
    finally:
        node.destroy_node()


def test_real_time_with_age_zero_and_lockstep_pair_the_same_stamp(ros):
    from rclpy.time import Time
    for params in ({"node.max_target_age_s": 0.0}, {"use_sim_time": True}):
        node = _node(law="npnv", handling="none", **params)
        try:
            sent = _capture(node)
            if node.lockstep:
                clock = node.get_clock()
                clock._set_ros_time_is_active(True)
                clock.set_ros_time_override(Time(nanoseconds=10**9,
                                                 clock_type=clock.clock_type))
            t0 = node.get_clock().now().nanoseconds
            _target(node, t0)
            _estimate(node, t0)
            assert sent == [t0]
            _estimate(node, t0 + 10 * MS)                # the target of t0 is not used
            assert sent == [t0]
            _target(node, t0 + 10 * MS)
            assert sent == [t0, t0 + 10 * MS]
            assert node.counts["answers_older_target"] == 0
            # lockstep counts no waits (the pairing is the protocol); real time does
            assert node.counts["target_waits"] == (0 if node.lockstep else 1)
        finally:
            node.destroy_node()


def _report(node):
    diags = []
    node.pub_diag.publish = diags.append
    node._diagnostics()
    st = diags[0].status[0]
    return st.level, st.message, dg.values_of(st)


def test_real_time_counts_an_estimate_dropped_unanswered(ros):
    node = _node(law="npnv", handling="none")
    try:
        sent = _capture(node)
        t0 = node.get_clock().now().nanoseconds
        _estimate(node, t0)
        _target(node, t0)
        assert sent == [t0]
        level, _msg, values = _report(node)
        assert level == dg.OK and values["estimates_dropped"] == "0"
        # e1: no target within node.max_target_age_s (0.05 s), it waits ...
        e1, e2 = t0 + 120 * MS, t0 + 130 * MS
        _estimate(node, e1)
        assert sent == [t0] and node.counts["target_waits"] == 1
        # ... e2's own target comes before e2 (e1's never comes): e2 is answered, e1 never
        _target(node, e2)
        _estimate(node, e2)
        assert sent == [t0, e2]
        assert node.counts["estimates_dropped"] == 1 and e1 not in node.estimates
        level, msg, values = _report(node)
        assert level == dg.WARN
        assert "dropped 1 estimate(s) unanswered" in msg and "answered first" in msg
        assert values["estimates_dropped"] == "1"
        # said once; the count stays in the values
        level, msg, values = _report(node)
        assert level == dg.OK and "dropped" not in msg
        assert values["estimates_dropped"] == "1" and values["targets_dropped"] == "0"
        # e1's target arriving late answers nothing (e1 is gone, older than the answered one)
        _target(node, e1)
        assert sent == [t0, e2]
    finally:
        node.destroy_node()


@pytest.mark.parametrize("params", [{}, {"use_sim_time": True}])
def test_the_full_pending_queues_count_what_they_drop(ros, params):
    from rclpy.time import Time
    node = _node(law="npnv", handling="none", **{"node.max_pending": 3}, **params)
    try:
        sent = _capture(node)
        if node.lockstep:
            clock = node.get_clock()
            clock._set_ros_time_is_active(True)
            clock.set_ros_time_override(Time(nanoseconds=10**9, clock_type=clock.clock_type))
        t0 = node.get_clock().now().nanoseconds
        # estimates with no target at all: the queue keeps 3, the 2 oldest are dropped
        for k in range(5):
            _estimate(node, t0 + 10 * k * MS)
        assert sent == [] and node.counts["estimates_dropped"] == 2
        level, msg, values = _report(node)
        assert level == dg.WARN and "dropped 2 estimate(s) unanswered" in msg
        assert "node.max_pending (3)" in msg and values["estimates_dropped"] == "2"
        # the newest estimate's target: answered, the 2 waiting older ones dropped
        _target(node, t0 + 40 * MS)
        assert sent == [t0 + 40 * MS] and node.counts["estimates_dropped"] == 4
        # targets with no estimate: 3 kept; in real time the one that answered stays in the
        # queue and is not counted when pushed out, so 5 new ones drop 2 unused either way
        for k in range(5, 10):
            _target(node, t0 + 10 * k * MS)
        assert node.counts["targets_dropped"] == 2
        level, msg, values = _report(node)
        assert level == dg.WARN and "dropped 2 estimate(s) unanswered and 2 target(s) unused" \
            in msg
        assert values["targets_dropped"] == "2"
        assert _report(node)[0] == dg.OK
    finally:
        node.destroy_node()
