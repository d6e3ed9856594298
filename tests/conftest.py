import hashlib
import os
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import zarr

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).parent.parent
#: the repository's data folder: the ICT-FaceKit identities, the james scan, the MPEG-4 tables
#: and the .fap files (data/README.md says what each is, its source and licence)
REPO_DATA = ROOT / "data"


def tree_state(path: Path) -> dict:
    """Every file under a folder with its size, time and content hash (to show nothing changed)."""
    out = {}
    if not path.exists():
        return out
    for p in sorted(path.rglob("*")):
        if p.is_file():
            st = p.stat()
            out[str(p.relative_to(path))] = (st.st_size, st.st_mtime_ns, hashlib.sha1(p.read_bytes()).hexdigest())
    return out


def store_arrays(store: Path | str) -> dict[str, np.ndarray]:
    """Every array of every node in a store (a path, or a URL through Zarr's fsspec store), read
    with plain zarr."""
    if "://" in str(store):
        from zarr.storage import FsspecStore
        store = FsspecStore.from_url(str(store), read_only=True, storage_options={"use_listings_cache": False})
    root = zarr.open_group(store if not isinstance(store, Path) else str(store), mode="r")
    out = {}
    nodes = root["nodes"] if "nodes" in root else None
    if nodes is None:
        return out

    def walk(group, prefix):
        for name, arr in group.arrays():
            out[f"{prefix}/{name}"] = arr[...]
        for name, sub in group.groups():
            walk(sub, f"{prefix}/{name}")
    walk(nodes, "nodes")
    return out


def write_graph(tmp: Path, text: str, name: str = "g.yaml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def blender_python() -> Path:
    """The Python of the bpy environment .ci/install makes (or DCSFLOW_BLENDER_PYTHON): the test
    fails without it on CI and is skipped elsewhere."""
    p = Path(os.environ.get("DCSFLOW_BLENDER_PYTHON", ROOT / ".venv-blender" / "bin" / "python"))
    if not p.exists():
        if os.environ.get("CI") == "true":
            pytest.fail("no Blender environment: .ci/install makes .venv-blender")
        pytest.skip("no .venv-blender (bash .ci/install makes it)")
    return p


def run(graph, store, out, *extra) -> int:
    from dcsflow.engine import cli
    return cli.main(["run", str(graph), "--store", str(store), "--out", str(out), *extra])


#: the tracked take's costliest node to rerun, which the tests that edit the take leave out
NICP_NODE = """\
  - id: nicp
    type: conform.nicp
    inputs: {scan: scan.overlap, landmarks: edited.landmarks, start: edited.head}
"""


def without_nicp(graph: Path) -> Path:
    """The tracked take's graph without conform.nicp, beside it: for the tests that edit the take
    and rerun it (the conformer and the filter show how far an edit reaches; nicp's own test
    reads the take as built)."""
    path = graph.with_name("without_nicp.yaml")
    text = graph.read_text()
    assert NICP_NODE in text
    path.write_text(text.replace(NICP_NODE, ""))
    return path

#: a 30-frame synthetic take through the rig, stereo, meshing, both trackers, the edits node,
#: FAPs, the conformer and the filter: shared by the landmark and conformer tests
TAKE_FRAMES = 30


@pytest.fixture(scope="session")
def tracked_take(tmp_path_factory):
    """The tracked take of a subject outside the fitters' basis (``subject.out_of_basis()``, the
    subject the conformers' benchmark gates on: an identity over all 100 of ICT-FaceKit's shapes,
    relief and bent expressions), so that no accuracy test reads the fitters' best case."""
    from dcs_synthetic.benchtakes import take_graph
    from dcs_synthetic.subject import out_of_basis
    text = take_graph(TAKE_FRAMES, frame_chunk=10, expression_seed=3, subject=out_of_basis()) + """\
  - id: table
    type: export.landmarks
    inputs: {landmarks: edited.landmarks, confidence: edited.confidence}
  - id: conform
    type: conform.rbf
    inputs: {scan: scan.overlap, landmarks: edited.landmarks}
""" + NICP_NODE + """\
  - id: smooth
    type: filter.gaussian
    inputs: {input: conform.mesh}
"""
    tmp = tmp_path_factory.mktemp("take")
    g = write_graph(tmp, text)
    assert run(g, tmp / "t.dcs", tmp / "out") == 0
    return tmp, g


def _group(item) -> str:
    """The xdist group of a test: "tracked_take" for the tests that need the tracked take, else its file's."""
    return "tracked_take" if "tracked_take" in getattr(item, "fixturenames", ()) else item.module.__name__


def pytest_collection_modifyitems(items):
    """The tests that need the tracked take are slow (it takes two to three minutes to build). For
    ``-n 2`` (pytest-xdist, ``--dist loadgroup``) they run on one worker, so it is built once;
    every other file's tests stay together, so a module's own fixture is built once too.

    xdist hands the groups out in the order of their first test (``--no-loadscope-reorder``, in
    pyproject.toml), so the groups are put in the order the longest run should start first: the
    tracked take's (the longest chain: it starts at once on one worker while the other takes the
    rest), then the groups with the most tests marked slow, then the most tests, so that no long
    group starts last and leaves the other worker idle. Within a group the tests keep their order."""
    groups = [_group(item) for item in items]
    slow, size = Counter(), Counter(groups)
    for item, group in zip(items, groups):
        if group == "tracked_take":
            item.add_marker(pytest.mark.slow)
        item.add_marker(pytest.mark.xdist_group(group))
        slow[group] += item.get_closest_marker("slow") is not None
    first = {group: i for i, group in reversed(list(enumerate(groups)))}
    rank = {group: (group != "tracked_take", -slow[group], -size[group], first[group]) for group in size}
    order = sorted(range(len(items)), key=lambda i: (rank[groups[i]], i))
    items[:] = [items[i] for i in order]


@pytest.fixture(scope="session")
def s3():
    from dcs_debug.s3server import S3Server
    server = S3Server()
    with pytest.MonkeyPatch.context() as mp:
        for k, v in server.env.items():
            mp.setenv(k, v)
        yield server
    server.stop()
