r"""``conceptact annotate DATASET``: set episode concepts from a file, a task template, a prompt or a web page.

Examples::

    conceptact annotate data/sort --class shape=cube,rectangle,cylinder --class color=red,green,blue,yellow \\
        --template "Pick up the {color} {shape} at location {location} and place it in area {target}" --class target=A,B
    conceptact annotate data/sort --file concepts.csv      # episode_index,shape,color,target
    conceptact annotate data/sort --interactive            # walks the unannotated episodes
    conceptact annotate data/sort --web                    # a page at http://127.0.0.1:8765/ with the videos
    conceptact annotate data/sort --web --template "Pick up the {color} {shape}"   # ... with suggestions

The schema comes from ``--schema``/``--class``, else from the dataset's ``meta/concepts.json``, else (file
and template imports) from the values seen. Validation happens before anything is written; the write
is atomic and keeps the previous ``concepts.json`` as ``concepts.json.bak``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from conceptact.cli.main import CLIError

if TYPE_CHECKING:  # loaded where used, so that `annotate --help` never imports numpy or pyarrow
    from conceptact.data.concepts_io import ConceptAnnotations
    from conceptact.data.reader import LeRobotDataset


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "annotate",
        help="set episode-level concept annotations of a dataset",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("dataset", type=Path, help="LeRobot dataset directory")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--file", type=Path, help="CSV (episode_index,<class>...) or JSON {episode: {class: value}}")
    src.add_argument(
        "--template",
        help='pattern over task strings, e.g. "Pick up the {color} {shape}" (with --web: shown as suggestions)',
    )
    src.add_argument("--interactive", action="store_true", help="prompt for each unannotated episode")
    web = p.add_argument_group("web page")
    web.add_argument("--web", action="store_true", help="annotate in a browser: episode videos and a picker per class")
    web.add_argument("--host", default="127.0.0.1", help="address to listen on (default: this machine only)")
    web.add_argument("--port", type=_port, default=8765, help="port to listen on (0: any free port)")
    web.add_argument("--open", action="store_true", help="open the page in the default browser")
    token = web.add_mutually_exclusive_group()
    token.add_argument(
        "--token", default=None, help="the token every request needs (default beyond localhost: a random one)"
    )
    token.add_argument(
        "--no-token", action="store_true", help="beyond localhost, serve without a token (anyone who can reach it)"
    )
    p.add_argument("--schema", type=Path, help='JSON schema: {"color": ["red", ...], ...} or a concepts.json')
    p.add_argument(
        "--class",
        dest="classes",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="add a concept class (repeatable, in order)",
    )
    p.add_argument("--replace", action="store_true", help="overwrite existing values that differ")
    p.add_argument(
        "--skip-unmatched",
        action="store_true",
        help="template: leave episodes whose task does not match unannotated instead of failing",
    )
    p.add_argument("--dry-run", action="store_true", help="validate and report; write nothing")
    p.set_defaults(func=run)


def _port(text: str) -> int:
    if not (text.isascii() and text.isdigit()) or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (0..65535)")
    return int(text)


def _initial(ds: LeRobotDataset, args) -> ConceptAnnotations | None:
    from conceptact.data.annotate import parse_schema
    from conceptact.data.concepts_io import ConceptAnnotations

    existing = ds.concepts
    schema = parse_schema(args.schema, args.classes, base=existing.schema if existing else None)
    if schema is not None and existing is not None:
        return existing if schema == existing.schema else existing.with_schema(schema)  # raises on orphans
    if schema is not None:
        return ConceptAnnotations(schema, num_episodes=ds.num_episodes)
    return existing


def _proposals(ds: LeRobotDataset, args, ann: ConceptAnnotations | None) -> dict[int, dict[str, str]]:
    from conceptact.data.annotate import assignments_from_template, read_assignments, template_fields

    if args.file is not None:
        return read_assignments(args.file)
    fields = template_fields(args.template)
    if ann is not None:
        unknown = [f for f in fields if f not in ann.schema.names]
        if unknown:
            raise CLIError(f"template placeholder(s) {unknown} are not concept classes {ann.schema.names}")
    found, unmatched = assignments_from_template(ds.episode_tasks, args.template)
    if unmatched and not found:
        raise CLIError(
            f"the template matches no episode's task. A template must match the whole task string, not its start; "
            f"the nearest task is {nearest_task(args.template, ds.episode_tasks)!r}"
        )
    if unmatched and not args.skip_unmatched:
        shown = ", ".join(f"{e}: {ds.episode_tasks[e]!r}" for e in unmatched[:3])
        raise CLIError(
            f"{len(unmatched)} episode task(s) do not match the template, which must match the whole task string "
            f"({shown}{' ...' if len(unmatched) > 3 else ''}); use --skip-unmatched to leave them unannotated"
        )
    return found


def nearest_task(template: str, tasks: list[str]) -> str:
    """The task string most like ``template`` with its placeholders taken out (what a user meant to match)."""
    import difflib
    import re

    bare = re.sub(r"\{[^}]*\}", "", template)
    return max(dict.fromkeys(tasks), key=lambda t: difflib.SequenceMatcher(None, bare, t).ratio())


def _first_frames(ds: LeRobotDataset, out_dir: Path):
    from conceptact.data.video import decode_window, write_png

    def paths(ep: int) -> list[Path]:
        result = []
        for key in ds.camera_keys:
            video, from_ts = ds.video_location(ep, key)
            frame = decode_window(video, from_ts, 1, ds.fps)[0]
            result.append(write_png(out_dir / f"episode_{ep:06d}_{key.split('.')[-1]}.png", frame))
        return result

    return paths


def _save_episode(ds: LeRobotDataset, schema):
    """Save one answered episode into the file as it is *now*: picks made meanwhile elsewhere (the web
    page, another import) are kept, not overwritten by this prompt's copy read at its start.
    """
    from conceptact.data.concepts_io import ConceptAnnotations
    from conceptact.data.format import CONCEPTS_PATH

    def save(ep: int, values: dict[str, str]) -> None:
        fresh = ConceptAnnotations.load(ds.root, num_episodes=ds.num_episodes)
        if fresh is None or fresh.schema != schema:
            raise CLIError(
                f"{ds.root / CONCEPTS_PATH} was deleted or given another schema by another process; "
                f"episode {ep}'s answers were not saved"
            )
        fresh.set(ep, values)
        fresh.save(ds.root)  # refuses if yet another write lands between this load and save

    return save


def _read_line() -> str | None:
    line = sys.stdin.readline()
    return None if line == "" else line.rstrip("\n")


def _serve(ds: LeRobotDataset, args, ann: ConceptAnnotations | None) -> int:
    from conceptact.annotator.app import bind, make_server, new_token, url_of
    from conceptact.annotator.store import AnnotationStore
    from conceptact.data.annotate import assignments_from_template, template_fields
    from conceptact.data.concepts_io import ConceptAnnotations, schema_from_values

    if args.template:
        fields = template_fields(args.template)
        if ann is None:  # the values the template finds define the schema, as for an import
            found, _unmatched = assignments_from_template(ds.episode_tasks, args.template)
            ann = ConceptAnnotations(schema_from_values(found.values(), fields), num_episodes=ds.num_episodes)
        unknown = [f for f in fields if f not in ann.schema.names]
        if unknown:
            raise CLIError(f"template placeholder(s) {unknown} are not concept classes {ann.schema.names}")
    if ann is None:
        raise CLIError(f"{args.dataset}: no concept schema; give --schema FILE, --class NAME=V1,V2,... or --template")
    if args.dry_run:
        raise CLIError("--dry-run does not apply to --web (the page saves each pick as it is made)")
    try:  # before the store, which may store a new schema: a busy port changes nothing on disk
        sock = bind(args.host, args.port)
    except OSError as err:
        raise CLIError(str(err)) from None
    try:
        store = AnnotationStore(ds, ann, template=args.template)
    except BaseException:
        sock.close()
        raise
    if args.token is not None and not args.token.strip():
        raise CLIError("--token: expected a non-empty token")
    local = args.host in ("127.0.0.1", "localhost", "::1")
    token = args.token if args.token is not None else (None if local or args.no_token else new_token())
    url = url_of(sock, token)
    cov = ann.coverage(ds.num_episodes)
    print(
        f"annotating {ds.root} ({ds.num_episodes} episodes: {cov['complete']} complete, {cov['partial']} partial, "
        f"{cov['none']} none) at {url}\nsaving to {store.concepts_path}; Ctrl-C stops",
        flush=True,
    )
    if args.template:
        print(f"template: suggestions for {len(store.suggestions)} of {ds.num_episodes} episodes", flush=True)
    if not local and token is None:
        print(
            f"warning: listening on {args.host} without a token: anyone who can reach it can edit the annotations",
            flush=True,
        )
    elif not local:
        print(
            f"listening on {args.host}: requests need the token in this URL (set as a cookie on first visit)",
            flush=True,
        )
    if args.open:
        import webbrowser

        webbrowser.open(url)
    try:
        make_server(store, host=args.host, token=token).run(sockets=[sock])
    except KeyboardInterrupt:  # uvicorn shuts down gracefully on Ctrl-C, then re-raises it
        pass
    final = ConceptAnnotations.load(ds.root, num_episodes=ds.num_episodes)
    cov = (final or ann).coverage(ds.num_episodes)
    print(f"stopped: {cov['complete']}/{cov['episodes']} complete, {cov['partial']} partial, {cov['none']} none")
    return 0


def run(args) -> int:
    from conceptact.data.annotate import canonicalise_case, prompt_episodes, template_fields
    from conceptact.data.concepts_io import ConceptAnnotations, schema_from_values
    from conceptact.data.format import CONCEPTS_PATH
    from conceptact.data.reader import LeRobotDataset

    if args.web and (args.file is not None or args.interactive):
        raise CLIError("--web cannot be combined with --file or --interactive")
    if not (args.web or args.file is not None or args.template or args.interactive):
        raise CLIError("annotate: give one of --file, --template, --interactive or --web")
    ds = LeRobotDataset(args.dataset, check_videos=False)
    ann = _initial(ds, args)
    if args.web:
        return _serve(ds, args, ann)
    if args.interactive:
        if ann is None:
            raise CLIError(f"{args.dataset}: no concept schema; give --schema FILE or --class NAME=V1,V2,...")
        todo = ann.unannotated(ds.num_episodes)
        if args.dry_run:
            print(f"{len(todo)} of {ds.num_episodes} episodes lack some concept")
            return 0
        if ann is not ds.concepts:
            ann.save(ds.root)  # a new/changed schema is stored before the first answer
        frames_dir = Path(tempfile.mkdtemp(prefix="conceptact-annotate-"))
        changed = prompt_episodes(
            ann,
            todo,
            ds.episode_tasks,
            _first_frames(ds, frames_dir),
            _read_line,
            sys.stdout,
            _save_episode(ds, ann.schema),
        )
        print(f"\nannotated {changed} episode(s); {len(ann.unannotated(ds.num_episodes))} still incomplete")
        return 0
    proposals = _proposals(ds, args, ann)
    if ann is None:
        order = template_fields(args.template) if args.template else None
        ann = ConceptAnnotations(schema_from_values(proposals.values(), order), num_episodes=ds.num_episodes)
    proposals = canonicalise_case(proposals, ann.schema)
    ann.update(proposals, replace=args.replace)
    cov = ann.coverage(ds.num_episodes)
    verb = "would set" if args.dry_run else "set"
    if not args.dry_run:
        ann.save(ds.root)
    print(
        f"{verb} concepts for {len(proposals)} episode(s) in {ds.root / CONCEPTS_PATH}: "
        f"{cov['complete']}/{cov['episodes']} complete, {cov['partial']} partial, {cov['none']} none"
    )
    return 0
