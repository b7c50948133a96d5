"""Every node of the graph answers ROS 2's parameter services as `ros2 param` on an
rmw_cyclonedds robot calls them (Humble and Jazzy use the same rcl_interfaces services and
the same request/reply layout): list, describe, get, set, set atomically, and
`/parameter_events` on a change.

The client side is tests/rmw_cyclone.py's ServiceClient on the Cyclone DDS Python binding
(the 16-byte rmw_cyclonedds request header, echoed in the reply). Each node has parameters
it applies while it runs (``dynamic`` in node_shell) and others it reads at start only,
which it describes as read_only and refuses to change, with the reason. Two changes are
checked for their effect on what the node publishes: detection's score threshold (1.0: no
item passes) and debug_image's rate limit.
"""

import time

from conftest import NAMES, REPO_ROOT, start_sim_graph, wait_until
from mujoco_bridge import ros2_types as rt
from rmw_cyclone import ServiceClient

SCENE = REPO_ROOT / "config" / "scenes" / "ci_plate.yaml"
BOOL, INTEGER, DOUBLE, STRING = 1, 2, 3, 4

# node: (a dynamic parameter, its new value, a read-only parameter)
NODES = {
    "camera": ("max_rate_hz", (DOUBLE, 8.0), "queue_size"),
    "detection": ("nms_threshold", (DOUBLE, 0.4), "model_path"),
    "env_classifier": ("rim_width_m", (DOUBLE, 0.02), "frame_queue"),
    "spanet": ("unknown_environment", (STRING, "WALL"), "model_path"),
    "action_selector": ("max_age_s", (DOUBLE, 2.5), "policy"),
    "arm_control": ("selector_timeout_s", (DOUBLE, 4.0), "free_space_force_n"),
    "debug_image": ("max_rate_hz", (DOUBLE, 0.0), "frame_queue"),
    "web_ui": ("image_rate_hz", (DOUBLE, 4.0), "token"),
}


def value(kind, v):
    field = {BOOL: "bool_value", INTEGER: "integer_value", DOUBLE: "double_value", STRING: "string_value"}[kind]
    return rt.ParameterValue(type=kind, **{field: v})


def plain(pv: rt.ParameterValue):
    return {BOOL: pv.bool_value, INTEGER: pv.integer_value, DOUBLE: pv.double_value,
            STRING: pv.string_value}.get(pv.type)


class ParamClient:
    """`ros2 param` for one node, as rmw_cyclonedds clients lay the requests out."""

    def __init__(self, participant, node: str):
        base = f"/{node}/"
        self.list = ServiceClient(participant, base + "list_parameters", rt.ListParametersRequest,
                                  rt.ListParametersResponse)
        self.get = ServiceClient(participant, base + "get_parameters", rt.GetParametersRequest,
                                 rt.GetParametersResponse)
        self.types = ServiceClient(participant, base + "get_parameter_types", rt.GetParameterTypesRequest,
                                   rt.GetParameterTypesResponse)
        self.describe = ServiceClient(participant, base + "describe_parameters", rt.DescribeParametersRequest,
                                      rt.DescribeParametersResponse)
        self.set = ServiceClient(participant, base + "set_parameters", rt.SetParametersRequest,
                                 rt.SetParametersResponse)
        self.set_atomically = ServiceClient(participant, base + "set_parameters_atomically",
                                            rt.SetParametersAtomicallyRequest, rt.SetParametersAtomicallyResponse)

    def wait(self):
        for c in (self.list, self.get, self.types, self.describe, self.set, self.set_atomically):
            c.wait_for_service(timeout=30)

    def value(self, name):
        return plain(self.get.call(names=[name]).values[0])

    def set_one(self, name, kind, v):
        return self.set.call(parameters=[rt.Parameter(name=name, value=value(kind, v))]).results[0]


def test_every_node_lists_gets_and_sets_parameters_for_an_rmw_cyclonedds_client(participant, launch, bin_path,
                                                                              tmp_path):
    bin_path("feeding-arm-control")
    web = tmp_path / "web_ui.yaml"
    web.write_text("web_ui:\n  ros__parameters:\n    token: do-not-tell-1234\n")
    graph = start_sim_graph(launch, SCENE, ros_args=["--params-file", str(web)])
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    events = DataReader(participant, Topic(participant, "rt/parameter_events", rt.ParameterEvent), qos=rt.qos(depth=50))
    clients = {n: ParamClient(participant, n) for n in NODES}
    for c in clients.values():
        c.wait()
    seen_events = []
    for node, (dyn, (kind, new), ro) in NODES.items():
        c = clients[node]
        listed = c.list.call(prefixes=[], depth=0).result.names
        assert dyn in listed and ro in listed and "use_sim_time" in listed, (node, listed)
        types = c.types.call(names=[dyn, "no_such_parameter"]).types
        assert list(types) == [kind, 0], (node, types)
        d = c.describe.call(names=[dyn, ro]).descriptors
        assert (d[0].name, d[0].type, d[0].read_only) == (dyn, kind, False), (node, d[0])
        assert d[1].read_only and d[1].description, (node, d[1])
        before_ro = c.value(ro)

        r = c.set_one(dyn, kind, new)
        assert r.successful, (node, r.reason)
        assert c.value(dyn) == new, node
        r = c.set_one(ro, *((STRING, "x") if isinstance(before_ro, str) else (DOUBLE, 1.0)))
        assert not r.successful and "read-only" in r.reason, (node, r)
        assert c.value(ro) == before_ro, node
        r = c.set_one(dyn, BOOL, True)
        assert not r.successful and dyn in r.reason, (node, r)
        r = c.set_one("no_such_parameter", DOUBLE, 1.0)
        assert not r.successful and "not a parameter" in r.reason, (node, r)
        # All or nothing: a good value beside a bad one changes neither.
        atomic = c.set_atomically.call(parameters=[rt.Parameter(name=dyn, value=value(kind, new)),
                                                   rt.Parameter(name=ro, value=value(STRING, "y"))]).result
        assert not atomic.successful and "read-only" in atomic.reason, (node, atomic)
        assert c.value(dyn) == new and c.value(ro) == before_ro, node
        wait_until(lambda: seen_events.extend(rt.take_all(events)) or
                   any(e.node == f"/{node}" and [p.name for p in e.changed_parameters] == [dyn] for e in seen_events),
                   timeout=10, what=f"/parameter_events from /{node}")
        assert f"parameter {dyn} set to" in graph.stderr(), node
    # The page's token is never given out.
    assert clients["web_ui"].value("token") == "", "the token parameter was readable"
    # Ranges and choices are checked as in a parameter file.
    r = clients["spanet"].set_one("unknown_environment", STRING, "SOUP")
    assert not r.successful and "ISOLATED" in r.reason, r
    r = clients["detection"].set_one("score_threshold", DOUBLE, 1.5)
    assert not r.successful and "outside" in r.reason, r
    r = clients["detection"].set_one("score_threshold", DOUBLE, float("nan"))
    assert not r.successful, r

    # The effect: no detection scores 1.0 or more, so the detector's output empties; back
    # at 0.2 (config/detection.yaml) the items return.
    detected = rt.reader(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_detected"],
                         rt.qos(depth=10))

    def newest_count():
        msgs = rt.take_all(detected)
        return len(msgs[-1].items) if msgs else None

    wait_until(lambda: (newest_count() or 0) > 0, timeout=60, what="detections")
    assert clients["detection"].set_one("score_threshold", DOUBLE, 1.0).successful
    wait_until(lambda: newest_count() == 0, timeout=20, what="no detections at threshold 1.0")
    assert clients["detection"].set_one("score_threshold", DOUBLE, 0.2).successful
    wait_until(lambda: (newest_count() or 0) > 0, timeout=20, what="detections back at 0.2")

    # debug_image at most 2 images per second (the camera gives 10).
    debug = rt.reader(participant, "sensor_msgs/msg/Image", NAMES["debug_image"], rt.qos(depth=50))
    wait_until(lambda: len(rt.take_all(debug)) > 0, timeout=30, what="debug images")
    assert clients["debug_image"].set_one("max_rate_hz", DOUBLE, 2.0).successful
    time.sleep(1.0)
    rt.take_all(debug)
    t0 = time.monotonic()
    n = 0
    while time.monotonic() - t0 < 4.0:
        n += len(rt.take_all(debug))
        time.sleep(0.05)
    rate = n / (time.monotonic() - t0)
    print(f"debug_image at max_rate_hz 2: {rate:.2f} images/s")
    assert 0.5 <= rate <= 2.5, rate
    assert graph.running(), graph.describe()
