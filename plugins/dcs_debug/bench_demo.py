"""Benchmark of the README's demo from scratch: its time and memory, what its store and exports
take a frame, ``dcsflow gc``, and the edit loop after a touch-up and a correction."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import dcsflow
from dcsflow import Benchmark, Figure, Store, at_most, run_measured

from .benchlib import DEMO, KEEPING_DEMO, per_frame_mb


#: the README's demo, in the folder the README's commands run in: this graph, its store beside it
README = DEMO.parents[1] / "README.md"
#: how often the page asks for the rerun's progress while it goes on (s; markup.js, refreshPending)
_PAGE_POLL = 0.5


def readme_commands() -> list[list[str]]:
    """The commands of README.md's block that edits a landmark after the demo, each split as a
    shell splits it (its comment dropped): the bench runs what the README says."""
    blocks = README.read_text().split("```")[1::2]
    block = next((b for b in blocks if "dcsflow landmarks edit" in b), None)
    if block is None:
        raise RuntimeError(f"{README}: no block with `dcsflow landmarks edit`: the demo's edit is not in the README")
    return [shlex.split(line, comments=True) for line in block.splitlines() if line.startswith("dcsflow ")]


def readme_command(commands: list[list[str]], *words: str) -> list[str]:
    """The README's command that begins ``dcsflow WORDS``."""
    found = next((c for c in commands if tuple(c[1:1 + len(words)]) == words), None)
    if found is None:
        raise RuntimeError(f"{README}: no `dcsflow {' '.join(words)}` after the demo")
    return found


def with_option(command: list[str], option: str, *values: str) -> list[str]:
    """The command with ``option`` given ``values`` (in place of what it gave, or added)."""
    if option not in command:
        return [*command, option, *values]
    at = command.index(option)
    return [*command[:at + 1], *values, *command[at + 1 + len(values):]]


def _dcsflow(command: list[str], cwd: Path, **popen) -> subprocess.CompletedProcess:
    """A ``dcsflow ...`` command line of the README run in ``cwd`` by this Python; RuntimeError if it fails."""
    done = subprocess.run([sys.executable, "-m", "dcsflow", *command[1:]], cwd=cwd, capture_output=True, text=True,
                          check=False, **popen)
    if done.returncode != 0:
        raise RuntimeError(f"`{shlex.join(command)}` exited {done.returncode}: {done.stderr[-2000:]}")
    return done


class _Page:
    """A ``dcsflow markup`` server of its own process, and its API."""

    def __init__(self, command: list[str], cwd: Path):
        self.proc = subprocess.Popen([sys.executable, "-m", "dcsflow", *with_option(command, "--port", "0")[1:]],
                                     cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        line = self.proc.stdout.readline()
        if "http://" not in line:
            self.proc.kill()
            raise RuntimeError(f"`{shlex.join(command)}` printed no address: {line!r}")
        self.url = line[line.index("http://"):].strip().rstrip("/")

    def get(self, path: str) -> bytes | None:
        """The answer's body, or None when it is not 200 (a chunk being rewritten: 503)."""
        try:
            with urllib.request.urlopen(self.url + path, timeout=30) as r:
                return r.read()
        except urllib.error.HTTPError:
            return None

    def post(self, path: str) -> dict:
        req = urllib.request.Request(self.url + path, b"{}", {"Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.loads(r.read())

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=30)


def _settled(answers: list[tuple[float, bytes | None]], final: bytes) -> float:
    """When the answers became the final one and stayed it: the time of the first of the last run
    of answers equal to it (inf when the last answer was another)."""
    at = None
    for t, body in answers:
        if body != final:
            at = None
        elif at is None:
            at = t
    return at if at is not None else float("inf")


def wait_ready(page: _Page, timeout: float = 60.0) -> None:
    """Ask what will rerun, as the page does after an edit, until the next rerun's process is ready
    (its imports done); RuntimeError after ``timeout``."""
    t0 = time.perf_counter()
    while not json.loads(page.get("/api/rerun")).get("ready"):
        if time.perf_counter() - t0 > timeout:
            raise RuntimeError(f"the mark-up page's rerun process was not ready after {timeout:g} s")
        time.sleep(_PAGE_POLL)


def page_rerun(page: _Page, frame: int) -> dict:
    """POST /api/rerun, as the page's Rerun button does, then what the page does while it goes
    on: GET its progress every _PAGE_POLL s, and GET the frame's conformed mesh and landmarks
    again each time the progress says a node computed the edited frames alone, when they are done,
    and when the rerun ends (markup.js, showProgress). The seconds until each was shown as
    it stands after the rerun (a reload from which on every reload gave the final answer), the
    whole rerun's seconds, and the lines `dcsflow run` printed about the edited frames.
    RuntimeError if the rerun fails or leaves the frame's mesh as it was."""
    paths = {"mesh": f"/api/frames/{frame}/generic", "landmarks": f"/api/frames/{frame}/landmarks"}
    before = page.get(paths["mesh"])
    t0 = time.perf_counter()
    page.post("/api/rerun")
    reloads: dict[str, list] = {k: [] for k in paths}
    told = (None, None)  # the progress's last lines about the edited frames
    while True:
        progress = json.loads(page.get("/api/rerun"))["progress"]
        ended = time.perf_counter() - t0
        if not progress["running"]:
            break
        now = (progress["edited_first"], progress["edited_done"])
        if now != told and any(now):
            for k, path in paths.items():
                reloads[k].append((time.perf_counter() - t0, page.get(path)))
        told = now
        time.sleep(_PAGE_POLL)
    if progress["returncode"] != 0:
        raise RuntimeError(f"the page's rerun exited {progress['returncode']}: {progress['log']}")
    final = {k: page.get(path) for k, path in paths.items()}
    if final["mesh"] == before:
        raise RuntimeError(f"the page's rerun left frame {frame}'s conformed mesh as it was: the edit reached nothing")
    shown = {k: _settled(reloads[k] + [(ended, final[k])], final[k]) for k in paths}
    return {"shown": shown, "seconds": ended, "edited_first": progress["edited_first"],
            "edited_done": progress["edited_done"]}


def _retracked(store: Path, frame: int, frames: int) -> int:
    """How many frames after ``frame`` landmarks.retrack tracked again (its status: not the track's own)."""
    status = Store.open(str(store), "r").read_frames("landmarks", "status", range(frame + 1, frames))
    return int((status[:, 0] != 0).sum())


def readme_edit(folder: Path, frames: int) -> dict:
    """The README's edit after the demo, as it stands (at frame 5 of a quick take, which has no
    frame 30), in ``folder`` (the demo's graph in graphs/, its store demo.dcs), rerun from the
    mark-up page's Rerun once its process is ready: ``page_rerun``'s figures, the frame, and the
    frames tracked again."""
    commands = readme_commands()
    edit = readme_command(commands, "landmarks", "edit")
    frame = int(edit[edit.index("--frame") + 1])
    if frame >= frames:
        frame = frames - 5
        edit = with_option(edit, "--frame", str(frame))
    page = _Page(readme_command(commands, "markup"), folder)
    try:
        page.get("/api/rerun")  # what will rerun, as the page asks when it opens
        _dcsflow(edit, folder)
        wait_ready(page)
        got = page_rerun(page, frame)
    finally:
        page.close()
    store = folder / readme_command(commands, "markup")[2]
    return got | {"frame": frame, "retracked": _retracked(store, frame, frames), "command": shlex.join(edit)}


def correction(folder: Path, frames: int, frame: int, mm: float) -> dict:
    """Landmark 2.1 moved ``mm`` along x from where it is at ``frame`` (`dcsflow landmarks show`
    and `edit` of the README at that frame) and the README's `dcsflow run ... --explain`: its
    seconds (the process's, start-up included), the frames tracked again, and per node the
    seconds its items took (from ``--json``)."""
    commands = readme_commands()
    show = with_option(readme_command(commands, "landmarks", "show"), "--frame", str(frame))
    rows = json.loads(_dcsflow([*show, "--json"], folder).stdout)["landmarks"]
    x, y, z = next(r["xyz"] for r in rows if r["id"] == "2.1")
    edit = with_option(with_option(readme_command(commands, "landmarks", "edit"), "--frame", str(frame)),
                       "--xyz", f"{x + mm:.4f}", f"{y:.4f}", f"{z:.4f}")
    _dcsflow(edit, folder)
    t0 = time.perf_counter()
    done = _dcsflow([*readme_command(commands, "run"), "--json"], folder)
    seconds = time.perf_counter() - t0
    summary = json.loads(done.stdout)
    store = folder / readme_command(commands, "markup")[2]
    return {"frame": frame, "mm": mm, "seconds": seconds, "ran": summary["ran"],
            "retracked": _retracked(store, frame, frames),
            "nodes": {n: s["seconds"] for n, s in summary["nodes"].items() if s["ran"]}}


def exported_mb(out: Path, frames: int) -> dict[str, float]:
    """MB a frame of each entry of an output folder (a file, or an exporter's folder)."""
    sizes: dict[str, float] = {}
    for f in out.rglob("*"):
        if f.is_file():
            top = f.relative_to(out).parts[0]
            sizes[top] = sizes.get(top, 0.0) + f.stat().st_size / frames / 1e6
    return sizes


def gzipped_exports(graph: Path, folder: Path, frames: int) -> dict[str, float]:
    """The demo's exports written again into a folder of their own with export.vrml's gzip on (an
    overlay of the demo's graph on its store: only the exporters run), MB a frame by entry."""
    packed = folder / "graphs" / "demo_wrz.yaml"
    packed.write_text(f"dcsflow: 1\nextends: {graph.name}\noverride:\n  models: {{params: {{gzip: true}}}}\n")
    _dcsflow(["dcsflow", "run", str(packed.relative_to(folder)), "--store", "demo.dcs", "--out", "out_wrz"], folder)
    return exported_mb(folder / "out_wrz", frames)


def demo(quick: bool):
    """The README's demo from scratch in a fresh process, its intermediates kept: its seconds, peak
    memory, the bytes its store and exports take a frame (and which nodes take the most bytes and
    the most seconds); then ``dcsflow gc`` by the demo's own graph, and the store a frame without
    its intermediates; then the README's edit, rerun from the mark-up page (``readme_edit``), and a
    5 mm correction at frame 10 run again by the README's command (``correction``)."""
    if not DEMO.exists():
        raise RuntimeError(f"{DEMO}: the demo graph is not there (a source checkout has it)")
    frames = 10 if quick else 50
    dropping = [n for n, b in dcsflow.load_graph(DEMO).nodes.items() if not b.decl.keep]
    with tempfile.TemporaryDirectory() as d:
        graph = Path(d) / "graphs" / "demo.yaml"  # where the README's commands find it, run in d
        graph.parent.mkdir()
        graph.write_text(KEEPING_DEMO.format(demo=DEMO, frames=frames,
                                             keep="".join(f"  {n}:\n    keep: true\n" for n in dropping)))
        got = run_measured(graph, Path(d) / "demo.dcs")
        kept = per_frame_mb(Store.open(str(Path(d) / "demo.dcs"), "r"), frames)
        exported = exported_mb(Path(d) / "out", frames)
        exports = sum(exported.values())
        graph.write_text(graph.read_text().replace("keep: true", "keep: false"))
        dcsflow.collect(dcsflow.load_graph(graph), str(Path(d) / "demo.dcs"))
        dropped = per_frame_mb(Store.open(str(Path(d) / "demo.dcs"), "r"), frames)
        edited = readme_edit(Path(d), frames)
        corrected = correction(Path(d), frames, min(10, frames - 5), 5.0)
        packed = sum(gzipped_exports(graph, Path(d), frames).values())
    largest = sorted(kept.items(), key=lambda kv: -kv[1])[:6]
    slowest = sorted(got.summary.nodes.items(), key=lambda kv: -kv[1].seconds)[:6]
    items = got.summary.ran
    page = f"the README's edit (`{edited['command']}`), Rerun on the mark-up page"
    return [
        at_most(f"{page}: frame {edited['frame']}'s mesh and landmarks served", max(edited["shown"].values()),
                3.0, "s"),
        Figure("  its mesh served", round(edited["shown"]["mesh"], 1), "s", "(for information)", True),
        Figure("  its landmarks served", round(edited["shown"]["landmarks"], 1), "s", "(for information)", True),
        at_most(f"{page}: the whole rerun", edited["seconds"], 25.0, "s"),
        Figure("  frames tracked again after the edited one", edited["retracked"], "frames", "(for information)", True),
        at_most(f"a {corrected['mm']:g} mm correction at frame {corrected['frame']}: the README's `dcsflow run`",
                corrected["seconds"], 30.0, "s"),
        Figure(f"  items run (of {items})", corrected["ran"], "items", "(for information)", True),
        Figure("  frames tracked again after the edited one", corrected["retracked"], "frames", "(for information)",
               True),
        *(Figure(f"  its seconds in {n}", round(s, 1), "s", "(for information)", True)
          for n, s in sorted(corrected["nodes"].items(), key=lambda kv: -kv[1])[:5]),
        at_most(f"demo, {frames} frames from scratch", got.summary.seconds, 120.0 * frames / 50, "s"),
        at_most("its store a frame, intermediates kept", sum(kept.values()), 5.0, "MB"),
        at_most(f"its store a frame, {', '.join(dropping) or 'nothing'} dropped (keep: false)", sum(dropped.values()),
                2.0, "MB"),
        Figure("its exports a frame", round(exports, 2), "MB", "(for information)", True),
        at_most("its exports a frame with export.vrml's param gzip on (the scans as .wrz)", packed, 8.0, "MB"),
        *(Figure(f"  exports a frame: {name}", round(mb, 2), "MB", "(for information)", True)
          for name, mb in sorted(exported.items(), key=lambda kv: -kv[1])[:6]),
        Figure("its peak resident memory", round(got.peak_mb), "MB", "(for information)", True),
        *(Figure(f"store a frame: {n}", round(mb, 2), "MB", "(for information)", True) for n, mb in largest),
        *(Figure(f"seconds a frame: {n}", round(s.seconds / frames, 3), "s", "(for information)", True)
          for n, s in slowest),
    ]


BENCHMARKS = [
    Benchmark("engine.demo", "the README's demo from scratch: its time and what its store takes a frame", demo,
              covers=("dcsflow", "dcs_capture", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_texture",
                      "dcs_landmarks", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_blendshapes", "dcs_export",
                      "dcs_markup")),
]
