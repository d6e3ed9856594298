"""The ``dcsflow`` command (docs/design.md, The command line). Exit codes: 0 success, 1 a work
item failed, 2 bad input detected before running. No traceback reaches the user for bad input."""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from pathlib import Path

from .version import __version__
from .errors import GraphErrors, RunError, StoreError, UserError
from .folder import folder_at, reached
from .numbers import NumberError, int_arg, parse_int

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse takes "-1e3" for an option (it knows only -1 and -1.5 as numbers): every
        # number is a value here, since no option looks like one
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-inf$|^-nan$", re.I)

    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _bad(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _frames(text: str) -> tuple[int, int]:
    try:
        a, b = text.split(":")
        lo, hi = parse_int(a) if a else 0, parse_int(b) if b else 1 << 62
    except NumberError as e:
        raise argparse.ArgumentTypeError(f"--frames {text!r}: {e}")
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames {text!r} must be A:B (frames A to B-1)")
    if lo < 0 or hi <= lo:
        raise argparse.ArgumentTypeError(f"--frames {text!r}: need 0 <= A < B")
    return lo, hi


def _load_graph(path: str):
    from . import graph as graph_mod
    return graph_mod.load(path)


def _defaults(graph_path: str, store: str | None, out: str | None) -> tuple[str, str]:
    stem = Path(graph_path).stem
    return store or f"{stem}.dcs", out or f"{stem}-out"


def _store_and_out(args) -> tuple[str, str]:
    """The store and output folder a command works on: as given, else the folder the last run of
    this graph on this store wrote to, else the defaults."""
    store, out = _defaults(args.graph, args.store, args.out)
    if args.out is None:
        out = _recorded_out(store, args.graph) or out
    return store, out


def _recorded_out(store: str, graph_path: str) -> str | None:
    """The output folder the last run of this graph on this store wrote to, if it recorded one."""
    from . import runrecord
    record = runrecord.read(reached(store).child("_dcsflow"))
    if record is None or record.graph != Path(graph_path).resolve():
        return None
    return str(record.out)


def cmd_validate(args) -> int:
    g = _load_graph(args.graph)
    print(f"ok: {args.graph}: {len(g.nodes)} nodes, {sum(len(n.decl.inputs) for n in g.nodes.values())} connections")
    return EXIT_OK


def cmd_run(args) -> int:
    from . import driver
    if args.scheduler and args.executor != "dask":
        return _bad("--scheduler names a Dask scheduler: it goes with --executor dask")
    g = _load_graph(args.graph)
    for name, node_id in [("--until", args.until)] + [("--force", f) for f in args.force]:
        if node_id is not None and node_id not in g.nodes:
            return _bad(f"{name} {node_id}: the graph has no node '{node_id}' (nodes: {', '.join(g.nodes)})")
    if args.frames is not None:
        from . import plan
        plan.check_frames(g, args.frames)
    store, out = _store_and_out(args)

    def say(line: str) -> None:
        print(line, file=sys.stderr)

    def told(event) -> None:  # the edited frames computed alone, then complete: the mark-up page's rerun reports both
        if event.kind in (driver.EDITED_FRAMES_FIRST, driver.EDITED_FRAMES_DONE):
            from . import plan
            of = f" of node '{event.item[0]}'" if event.item else ""
            say(f"{event.kind}: frames {plan.frame_spans(event.frames)}{of}, in {event.seconds:.1f} s")

    summary = driver.run(
        g, store, out, executor=args.executor, workers=args.workers, scheduler=args.scheduler, frames=args.frames,
        until=args.until, force=tuple(args.force), keep_going=args.keep_going,
        explain=(lambda line: say(f"explain: {line}")) if args.explain else None,
        progress=not args.json, warn=lambda line: say(f"warning: {line}"), repair=args.repair, on_event=told)
    if args.repair:
        say(f"repair: {len(summary.repaired)} damaged items found and recomputed" if summary.repaired
            else "repair: every stored output matches what its item wrote")
    if summary.skipped:
        say(f"skipped: {', '.join(summary.skipped)}: they write files of the whole take, and --frames "
            f"{args.frames[0]}:{args.frames[1] if args.frames[1] < 1 << 62 else ''} covers part of it")
    if summary.recorded:
        say(f"recorded warnings ({len(summary.recorded)}, raised when the items this run reused last ran):")
        for w in summary.recorded:
            say(f"  {w.line()}")
    for f in summary.failures:
        say(f"failed: {f}")
    if summary.not_run:
        say(f"{summary.not_run} items were not run because an item they need failed"
            + ("" if args.keep_going else " or the run stopped at the first failure (--keep-going runs the rest)"))
    if args.json:
        print(json.dumps(summary.to_json()))
    say(f"{'failed' if summary.failed else 'done'}: ran {summary.ran}, cached {summary.cached}, "
        f"failed {summary.failed} in {summary.seconds:.1f} s")
    folder = folder_at(store)
    say(f"store: {folder.local.resolve() if folder.local is not None else folder}")
    if Path(out).exists():
        say(f"outputs: {Path(out).resolve()}")
    return EXIT_FAILED if summary.failed else EXIT_OK


def cmd_status(args) -> int:
    from . import status
    g = _load_graph(args.graph)
    store, out = _store_and_out(args)
    result = status.status(g, store, out, sizes=True)
    if args.json:
        print(json.dumps({n: s.to_json() for n, s in result.items()}))
        return EXIT_OK
    width = max((len(n) for n in [*result, "(total)"]), default=7)
    for node_id, s in result.items():
        state = ("fresh" if not s.stale else f"{s.stale} stale") + (f", {s.dropped} dropped" if s.dropped else "")
        state += f", {len(s.warnings)} warning{'s' * (len(s.warnings) != 1)}" if s.warnings else ""
        print(f"{node_id:<{width}}  {s.fresh + s.stale:5d} items  {state:<18}  {_stored(s.stored_bytes, s.frames)}")
        for r in s.reasons[:20]:
            print(f"{'':<{width}}    {r}")
        if len(s.reasons) > 20:
            print(f"{'':<{width}}    ... and {len(s.reasons) - 20} more")
    if any(s.warnings for s in result.values()):
        print(f"{'':<{width}}  (`dcsflow warnings {store}` lists the warnings recorded with the items)")
    frames = max((s.frames for s in result.values()), default=0)
    print(f"{'(total)':<{width}}  {_stored(sum(s.stored_bytes for s in result.values()), frames)}")
    return EXIT_OK


def cmd_warnings(args) -> int:
    from . import warnings_record
    from .manifest import Manifest
    from .store import Store
    manifest = Manifest(Store.open(args.store, "r").engine_dir, read_only=True)
    ran = sorted(n for n, st in manifest.nodes.items() if st.sig)
    if args.node is not None and args.node not in ran:
        return _bad(f"--node {args.node}: no node '{args.node}' has run on {args.store} (nodes: {', '.join(ran)})")
    found = warnings_record.of_manifest(manifest, args.node)
    if args.json:
        print(json.dumps([w.to_json() for w in found]))
        return EXIT_OK
    for w in found:
        print(w.line() + (f"  {json.dumps(w.warning.values)}" if w.warning.values else ""))
    of = f"node '{args.node}'" if args.node is not None else "its items"
    print(f"{len(found)} warning{'s' * (len(found) != 1)} recorded with {of} in {args.store}")
    return EXIT_OK


def cmd_gc(args) -> int:
    from . import driver, runrecord
    from .store import Store
    folder = reached(args.store)
    if not folder.exists("zarr.json"):
        return _bad(f"{args.store} is not a dcsflow store")
    engine_dir = folder.child("_dcsflow")
    record = runrecord.read(engine_dir)
    graph_path = args.graph or (str(record.graph) if record is not None else None)
    if graph_path is None:
        return _bad(f"{args.store}: no run recorded, so no graph to say what to keep: give --graph GRAPH")
    g = _load_graph(graph_path)
    before = Store.open(args.store, "r")
    sizes = {n: before.stored_bytes(n) for n in g.nodes}
    dropped = driver.collect(g, args.store)
    after = Store.open(args.store, "r")
    freed = {n: sizes[n] - after.stored_bytes(n) for n in sorted({n for n, _ in dropped})}
    for node, n_bytes in freed.items():
        print(f"{node}: {sum(1 for d, _ in dropped if d == node)} items dropped, {n_bytes / 1e6:.1f} MB freed")
    print(f"gc: {len(dropped)} items dropped ({sum(freed.values()) / 1e6:.1f} MB) by {graph_path}'s keep: false"
          if dropped else f"gc: nothing to drop ({graph_path} marks no node keep: false whose readers are all done)")
    return EXIT_OK


def _stored(n_bytes: int, frames: int) -> str:
    """Bytes in the store, in MB, and a frame's share of them."""
    text = f"{n_bytes / 1e6:9.1f} MB"
    return text + (f"  ({n_bytes / 1e6 / frames:.2f} MB a frame)" if frames and n_bytes else "")


def cmd_graph(args) -> int:
    from . import drawing, status
    g = _load_graph(args.graph)
    output = Path(args.output or f"{Path(args.graph).stem}.svg")
    if output.suffix not in (".svg", ".html"):
        return _bad(f"-o {output}: write .svg or .html")
    statuses = None
    if args.store is not None:
        store, out = _store_and_out(args)
        statuses = status.status(g, store, out)
    output.write_text(drawing.draw(g, statuses, args.graph if output.suffix == ".html" else None))
    print(f"wrote {output}")
    return EXIT_OK


def cmd_plugins(args) -> int:
    from . import registry, schema
    reg = registry.load()
    if args.schema:
        print(json.dumps(schema.graph_schema(reg), indent=2))
        return EXIT_OK
    nodes = [dict(reg.nodes[t].describe(), plugin=reg.node_plugin[t]) for t in sorted(reg.nodes)]
    failures = [{"plugin": f.plugin, "reason": f.reason} for f in reg.failures]
    if args.json:
        print(json.dumps({"nodes": nodes, "types": [t.describe() for t in reg.types], "failures": failures}, indent=2))
        return EXIT_OK
    for n in nodes:
        print(f"{n['type']}  v{n['version']}  [{n['footprint']}]  from {n['plugin']}")
        if n["doc"]:
            print(f"    {n['doc'].splitlines()[0]}")
        for p in n["inputs"]:
            print(f"    in   {p['name']}: {p['type']}{' (optional)' if p['optional'] else ''}")
        for p in n["outputs"]:
            print(f"    out  {p['name']}: {p['type']}")
        for p in n["params"]:
            units = f" {p['units']}" if p.get("units") else ""
            print(f"    param {p['name']} = {p['default']!r}{units}  ({p['allowed']})  {p['doc']}")
    for f in failures:
        print(f"failed to load: {f['plugin']}: {f['reason']}", file=sys.stderr)
    return EXIT_OK


def _figures_doc(args, names: list[str]) -> Path | None:
    """The document ``--figures`` writes into, checked before any benchmark runs."""
    from . import figures
    if not args.figures:
        return None
    if args.quick:
        raise UserError("--figures writes the figures of full runs into the docs: not with --quick")
    doc = Path(args.figures)
    if not doc.is_file():
        raise UserError(f"--figures {doc}: no such file")
    figures.tables_for(doc, names)
    return doc


def cmd_bench(args) -> int:
    from . import bench, figures, registry
    reg = registry.load()
    chosen = [b for b in reg.benchmarks() if not args.only or any(o in b.name for o in args.only)]
    if args.mark_stale:
        return _mark_stale(Path(args.mark_stale), chosen)
    doc = _figures_doc(args, [b.name for b in chosen])
    measured = f"{time.strftime('%Y-%m-%d')}, commit {figures.commit(doc.parent if doc else Path.cwd(), doc)}"
    results, all_ok = [], True
    report = sys.stderr if args.json else sys.stdout  # with --json, stdout holds the JSON alone
    for b in chosen:
        print(f"bench {b.name}: {b.doc}", file=report, flush=True)
        t0 = time.perf_counter()
        try:
            got = b.run(args.quick)
        except Exception as e:  # one benchmark's failure is reported and ends none of the others
            all_ok = False
            print(f"  FAIL {b.name}: {type(e).__name__}: {e}", file=report, flush=True)
            results.append({"name": b.name, "seconds": round(time.perf_counter() - t0, 2), "failed": repr(e),
                            "figures": []})
            continue
        for f in got:
            all_ok &= bool(f.ok)
            print(f"  {'ok ' if f.ok else 'MISS'} {f.name}: {f.value} {f.unit} (target {f.target})", file=report)
        results.append({"name": b.name, "seconds": round(time.perf_counter() - t0, 2),
                        "figures": [f.to_json() for f in got]})
        if doc:  # written as each benchmark ends, so that a later one's failure loses nothing
            figures.write(doc, results[-1:], bench.machine(), measured)
            print(f"  figures written into {doc}", file=report, flush=True)
    if args.json:
        print(json.dumps({"machine": bench.machine(), "measured": measured, "quick": args.quick,
                          "benchmarks": results}, indent=2))
    return EXIT_OK if all_ok else EXIT_FAILED


def _mark_stale(doc: Path, chosen: list) -> int:
    """``bench --mark-stale DOC``: each table of DOC says whether the code it measures changed since."""
    from . import staleness
    if not doc.is_file():
        raise UserError(f"--mark-stale {doc}: no such file")
    try:
        stale = staleness.stale_tables(doc, {b.name: b.covered() for b in chosen})
    except ValueError as e:
        raise UserError(f"--mark-stale: {e}") from None
    staleness.mark(doc, stale, {b.name for b in chosen})
    for name, why in sorted(stale.items()):
        print(f"stale: {name}: {why}")
    print(f"{len(stale)} of the tables of {doc} stale")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="dcsflow", description="3D facial performance capture to animation data.")
    p.add_argument("--version", action="version", version=f"dcsflow {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run a graph, recomputing only what is stale")
    r.add_argument("graph")
    r.add_argument("--store", help="the take store (default: <graph stem>.dcs)")
    r.add_argument("--out", help="folder for exported files (default: the one the last run of this graph on the "
                   "store wrote to, else <graph stem>-out)")
    r.add_argument("--frames", type=_frames, help="only frames A:B (and what they need)")
    r.add_argument("--executor", choices=("serial", "processes", "dask"), default="serial")
    r.add_argument("--workers", type=int_arg, help="worker processes (processes executor, or a Dask LocalCluster)")
    r.add_argument("--scheduler", help="address of a Dask scheduler")
    r.add_argument("--until", metavar="NODE", help="run only NODE and what it needs")
    r.add_argument("--force", metavar="NODE", action="append", default=[], help="rerun NODE's items even if fresh")
    r.add_argument("--keep-going", action="store_true", help="after a failed item, run everything that does not need it")
    r.add_argument("--explain", action="store_true", help="say why each item that runs is stale")
    r.add_argument("--repair", action="store_true",
                   help="first read back every stored output, check it against its digest, recompute what is damaged")
    r.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    r.set_defaults(fn=cmd_run)

    v = sub.add_parser("validate", help="check a graph file without running it")
    v.add_argument("graph")
    v.set_defaults(fn=cmd_validate)

    pl = sub.add_parser("plugins", help="list node types, their ports and params, and plugins that failed")
    pl.add_argument("--json", action="store_true")
    pl.add_argument("--schema", action="store_true", help="print a JSON Schema of graph files")
    pl.set_defaults(fn=cmd_plugins)

    s = sub.add_parser("status", help="per node: items fresh and stale, and why")
    s.add_argument("graph")
    s.add_argument("--store")
    s.add_argument("--out", help="the run's output folder (default: the one the last run of this graph on the "
                   "store wrote to, else <graph stem>-out)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(fn=cmd_status)

    gc = sub.add_parser("gc", help="drop now the per-frame outputs a graph marks keep: false, once what reads them "
                        "is done")
    gc.add_argument("store")
    gc.add_argument("--graph", help="the graph that says what to keep (default: the store's last run's)")
    gc.set_defaults(fn=cmd_gc)

    w = sub.add_parser("warnings", help="the warnings a store's nodes raised when its items last ran, kept with the "
                       "items")
    w.add_argument("store")
    w.add_argument("--node", metavar="ID", help="only this node's")
    w.add_argument("--json", action="store_true", help="a JSON list: node, item, chunk, frames, frame, text, values")
    w.set_defaults(fn=cmd_warnings)

    gr = sub.add_parser("graph", help="draw a graph (Graphviz), coloured by what a run would do with --store")
    gr.add_argument("graph")
    gr.add_argument("--store", help="colour each node by its items' freshness in this store")
    gr.add_argument("--out", help="the run's output folder, with --store (default: the last run's)")
    gr.add_argument("-o", "--output", help="the drawing: .svg or .html (default: <graph stem>.svg)")
    gr.set_defaults(fn=cmd_graph)

    b = sub.add_parser("bench", help="run the benchmark suite")
    b.add_argument("--quick", action="store_true", help="smaller sizes, for CI")
    b.add_argument("--json", action="store_true")
    b.add_argument("--only", action="append", default=[], help="benchmarks whose name contains this")
    b.add_argument("--figures", metavar="DOC", help="write each benchmark's figures into its table in DOC "
                   "(marked '<!-- bench: NAME -->' ... '<!-- /bench -->'), with the date, machine and commit")
    b.add_argument("--mark-stale", metavar="DOC", help="run nothing: mark the tables in DOC whose benchmark's code "
                   "has changed since the commit they were measured at, and unmark the others")
    b.set_defaults(fn=cmd_bench)
    _plugin_commands(sub)
    return p


def _plugin_commands(sub) -> None:
    """The subcommands plugins add (the ``dcsflow_commands`` hook), after the engine's own, and
    ``plot`` with the kinds of picture they add (``dcsflow_plots``)."""
    from . import registry
    reg = registry.load()
    for name, cmd in sorted(reg.commands.items()):
        if name in sub.choices:
            print(f"warning: plugin {reg.command_plugin[name]} adds a command '{name}', which dcsflow has: "
                  "the plugin's is not used", file=sys.stderr)
            continue
        parser = sub.add_parser(name, help=cmd.help)
        cmd.arguments(parser)
        parser.set_defaults(fn=cmd.run)
    if reg.plots and "plot" not in sub.choices:
        plot = sub.add_parser("plot", help="pictures of what is in a store")
        kinds = plot.add_subparsers(dest="what", required=True, metavar="KIND")
        for name, cmd in sorted(reg.plots.items()):
            parser = kinds.add_parser(name, help=cmd.help)
            cmd.arguments(parser)
            parser.set_defaults(fn=cmd.run)


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # argparse's, its message printed: 2 for a bad argument, 0 after --help
        return e.code if isinstance(e.code, int) else EXIT_BAD_INPUT
    if getattr(args, "workers", None) is not None and args.workers < 1:
        return _bad("--workers must be at least 1")
    try:
        return args.fn(args)
    except GraphErrors as e:
        for err in e.errors:
            print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (UserError, StoreError) as e:
        return _bad(str(e))
    except RunError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("interrupted: finished items are kept; run again to continue", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (`| head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
