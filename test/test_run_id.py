"""A run owns its domain: every node reports its run id, and a second run's plant on the same
domain is reported by every node of the running graph, and stops its recorder with a labelled bag."""

from __future__ import annotations

import subprocess
import sys

import pytest
from helpers import ROOT, Graph, next_domain, wait_for

from susp_ros.apps.run import node_command
from susp_ros.bag.reader import read_bag
from susp_ros.model.params import default_config_path
from susp_ros.ros.spec import graph_spec
from susp_ros.wire import topics as tp

pytestmark = pytest.mark.ros
OTHER_RUN = "other0run0id"  # the intruder's run id (letters and digits, as a run id)
ANOTHER = "another run on this domain"


def _reported_run_ids(g: Graph) -> dict[str, str]:
    """{node: run id} of the configuration reports heard so far (the last one of each node)."""
    out = {}
    for e in list(g.events):
        if e["topic"] == tp.CONFIG.name and e["name"].endswith(" configuration"):
            out[e["name"].removeprefix("susp_ros: ").removesuffix(" configuration")] = e.get("run_id", "")
    return out


def test_nodes_without_a_run_id_take_the_plants():
    """Nodes started by hand without run_id: the plant draws one, controller and road take it."""
    nodes = {spec.name: spec.parameters for spec in graph_spec("same_time", "passive", "lockstep", 600.0, None)}
    for parameters in nodes.values():
        del parameters["run_id"]
    with Graph(nodes, next_domain()) as g:
        assert wait_for(lambda: len(set(_reported_run_ids(g).values()) - {""}) == 1
                        and len(_reported_run_ids(g)) == 3 and "" not in _reported_run_ids(g).values(), 60), \
            _reported_run_ids(g)
        (run_id,) = set(_reported_run_ids(g).values())
        assert run_id.isalnum() and len(run_id) == 12


def test_second_plant_of_another_run_is_reported_and_not_recorded(tmp_path):
    bag = tmp_path / "bag"
    specs = graph_spec("different_time", "fl_lqr", "lockstep", 600.0, bag)
    run_id = specs[0].parameters["run_id"]
    nodes = {spec.name: spec.parameters for spec in specs}
    with Graph(nodes, next_domain()) as g:
        # the run is under way, plant, controller and road report the run's id (the recorder's is in its label)
        g.wait_sim_time(0.2, timeout=90)
        reporting = ("plant", "controller", "road")
        assert wait_for(lambda: _reported_run_ids(g) == dict.fromkeys(reporting, run_id), 30), _reported_run_ids(g)
        intruder_log = open(g.logs / "intruder.log", "w")  # noqa: SIM115 - closed below
        intruder_params = {"run_id": OTHER_RUN, "duration": 600.0, "min_subscribers": 0}
        intruder = subprocess.Popen(
            node_command("plant", default_config_path(), intruder_params),
            env=g.env, cwd=ROOT, stdout=intruder_log, stderr=subprocess.STDOUT, start_new_session=True,
        )
        try:
            # the run's plant, controller, road and recorder each say so on /diagnostics (ERROR) ...
            for name in ("plant", "controller", "road", "recorder"):
                # (the intruder, a plant too, reports the run's plant as well: take the run's own node's report)
                e = g.wait_event(lambda e, name=name: e["name"] == f"susp_ros: {name}" and e["message"] == ANOTHER
                                 and e.get("run_id") == run_id, 60)
                assert e["other_run_id"] == OTHER_RUN and e["run_id"] == run_id and e["other_node"] == "plant"
            # ... the recorder stops at once with one line, exit status 2
            assert g.procs["recorder"].wait(timeout=60) == 2
        finally:
            intruder.send_signal(2)
            try:
                intruder.wait(timeout=30)
            except subprocess.TimeoutExpired:
                intruder.kill()
            intruder_log.close()
        errors = [line for line in g.log("recorder").splitlines() if line.startswith("error:")]
        assert len(errors) == 1 and OTHER_RUN in errors[0] and "mixed_runs" in errors[0], g.log("recorder")
        for name in ("plant", "controller", "road", "recorder"):  # one log line per node
            assert sum(ANOTHER in line for line in g.log(name).splitlines() if "[ERROR]" in line) == 1, g.log(name)
        # the intruder hears the run as another run too
        assert ANOTHER in (g.logs / "intruder.log").read_text()
    # the bag is refused by its label, and what it holds of the configuration is the run's only
    meta = read_bag(bag)
    label = meta.metadata["custom_data"]
    assert label["run_id"] == run_id and OTHER_RUN in label["mixed_runs"], label
    assert label["status"].startswith("mixed runs: ") and OTHER_RUN in label["status"]
    config_runs = set()
    for m in meta[tp.CONFIG.name]:
        for st in m.msg.status:
            config_runs |= {kv.value for kv in st.values if kv.key == "run_id"}
    assert run_id in config_runs
    assert label["controller"] == "fl_lqr" and label["scenario"] == "different_time"  # the run's facts
    # report refuses the bag in one line naming its status
    from helpers import assert_one_line_error, run_cli

    assert_one_line_error(run_cli("susp_ros.report", str(bag), "--out", str(tmp_path / "r")), "mixed runs")
    assert not (tmp_path / "r").exists()


if __name__ == "__main__":
    raise SystemExit(pytest.main([__file__, *sys.argv[1:]]))
