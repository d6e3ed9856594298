"""The mark-up page's Rerun: the process that runs the graph is started ahead, with the engine and
the plugins imported, and handed the command line when Rerun is pressed; while it runs, what
will rerun is not asked (it would take the run's time)."""

from dcsflow import Journal, Store
from dcs_markup.rerun import Rerun

from conftest import run, write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 30, width: 3}}
  - {id: scaled, type: debug.scale, inputs: {x: src.y}, params: {cost_ms: 300}}
"""


def test_the_rerun_is_the_process_started_ahead_and_runs_the_last_graph(tmp_path):
    graph, store = write_graph(tmp_path, GRAPH), tmp_path / "s.dcs"
    assert run(graph, store, tmp_path / "out") == 0
    st = Store.open(str(store))
    rerun = Rerun(str(store), st.engine_dir)
    assert rerun.pending()["known"]  # the page opens: what will rerun, and the next rerun's process started
    waiting = rerun._waiting
    assert waiting is not None and waiting.poll() is None
    assert rerun._ready.wait(timeout=60) and rerun.pending()["ready"]  # its imports done
    Journal(st.engine_dir).set("debug", 15, "y", [9.0, 9.0, 9.0])
    assert rerun.pending()["nodes"]["scaled"]["stale"] == 1
    assert rerun.start()["running"]
    assert rerun._proc is waiting  # the process that waited is the one that runs
    assert rerun.pending() == {"known": False, "running": True,
                               "why": "a rerun is going on: what is left to do is known when it ends"}
    assert waiting.wait(timeout=60) == 0
    state = rerun.state()
    assert state["returncode"] == 0 and "done: ran 2, cached 4" in state["log"], state["log"]
    # per node how far it is, a line per item done or found cached (the log is no terminal)
    assert "progress: 3/3 src frames " in state["log"] and "progress: 3/3 scaled frames " in state["log"]
    assert state["edited_done"].startswith("edited frames done: frames 15")
    assert rerun.pending()["nodes"] == {}
    following = rerun._waiting  # the next rerun's, started once this one ended
    assert following is not None and following is not waiting and following.poll() is None
    rerun.close()
    assert following.poll() == 0 and rerun._waiting is None
