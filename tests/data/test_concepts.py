"""Concept annotations: the sidecar file, and import by template, file and interactive prompt."""

from __future__ import annotations

import errno
import io
import json

import pytest

from conceptact import dirlock
from conceptact.cli.main import main
from conceptact.concepts import ConceptSchema
from conceptact.data import ConceptAnnotations, LeRobotDataset
from conceptact.data.annotate import assignments_from_template, parse_schema
from conceptact.data.concepts_io import ConcurrentEditError

from .conftest import SCHEMA, make_dataset


def test_writer_stores_episode_concepts_by_name(dataset_root):
    data = json.loads((dataset_root / "meta/concepts.json").read_text())
    assert data["version"] == 1 and data["schema"] == SCHEMA.to_list()
    assert data["episodes"] == {
        "0": {"shape": "cube", "color": "red"},
        "1": {"shape": "cylinder", "color": "green"},
    }
    ann = LeRobotDataset(dataset_root).concepts
    assert ann.encode(1) == [1, 1] and ann.encode(2) == [-1, -1]  # every frame of ep 1 maps to these


def test_annotations_validate_and_map_numbers():
    ann = ConceptAnnotations(SCHEMA, num_episodes=3)
    ann.set(0, {"shape": "2", "color": 0})  # numbers are value indices
    assert ann.get(0) == {"shape": "rectangle", "color": "red"}
    ann.set(1, {"color": "blue"})
    assert ann.coverage() == {
        "episodes": 3,
        "complete": 1,
        "partial": 1,
        "none": 1,
        "per_class": {"shape": 1, "color": 2},
    }
    assert ann.value_counts()["color"] == {"red": 1, "green": 0, "blue": 1}
    with pytest.raises(ValueError, match="already annotated differently"):
        ann.set(1, {"color": "red"}, replace=False)
    with pytest.raises(ValueError, match="index 5 out of range"):
        ann.set(1, {"color": 5})
    with pytest.raises(ValueError):  # all-or-nothing: the valid first entry is not applied either
        ann.update({2: {"shape": "cube"}, 3: {"shape": "cube"}})
    assert ann.get(2) == {}


def test_schema_change_keeps_compatible_annotations():
    ann = ConceptAnnotations(SCHEMA, {0: {"color": "green"}}, num_episodes=1)
    bigger = ConceptSchema.from_dict({"color": ["blue", "green", "red", "yellow"], "zone": ["A", "B"]})
    moved = ann.with_schema(bigger)
    assert moved.encode(0) == [1, -1]  # stored by name, so reordering values keeps the meaning
    with pytest.raises(ValueError, match="orphan.*episode 0: class 'color'"):
        ann.with_schema(ConceptSchema.from_dict({"zone": ["A", "B"]}))


def test_save_is_atomic_and_keeps_a_backup(tmp_path):
    (tmp_path / "meta").mkdir()
    ann = ConceptAnnotations(SCHEMA, {0: {"color": "red"}})
    ann.save(tmp_path)
    first = (tmp_path / "meta/concepts.json").read_bytes()
    ann.set(0, {"color": "blue"})
    ann.save(tmp_path)
    assert (tmp_path / "meta/concepts.json.bak").read_bytes() == first
    assert ConceptAnnotations.load(tmp_path).get(0) == {"color": "blue"}
    assert sorted(p.name for p in (tmp_path / "meta").iterdir()) == ["concepts.json", "concepts.json.bak"]


def test_template_regex_is_literal_and_whitespace_tolerant():
    found, unmatched = assignments_from_template(
        ["Pick up the red cube (zone A)", "pick up the  green   cylinder (zone B)", "Push the cube"],
        "Pick up the {color} {shape} (zone {target})",
    )
    assert found == {
        0: {"color": "red", "shape": "cube", "target": "A"},
        1: {"color": "green", "shape": "cylinder", "target": "B"},
    }
    assert unmatched == [2]


def test_cli_template_import_infers_schema(tmp_path, capsys):
    root = make_dataset(tmp_path / "ds", concepts=False)
    assert main(["annotate", str(root), "--template", "Pick up the {color} {shape}"]) == 0
    ann = LeRobotDataset(root).concepts
    assert ann.schema.names == ["color", "shape"] and ann.schema["color"].values == ("red", "green", "blue")
    assert ann.get(2) == {"color": "blue", "shape": "rectangle"}


def test_cli_template_with_explicit_schema_and_case(tmp_path):
    root = make_dataset(tmp_path / "ds", concepts=False)
    rc = main(
        [
            "annotate",
            str(root),
            "--template",
            "Pick up the {color} {shape}",
            "--class",
            "shape=cube,cylinder,rectangle",
            "--class",
            "color=Red,Green,Blue,Yellow",
        ]
    )
    assert rc == 0
    assert LeRobotDataset(root).concepts.get(0) == {"shape": "cube", "color": "Red"}


def test_cli_file_import_csv_and_json(fresh_root, tmp_path):
    csv_path = tmp_path / "c.csv"
    csv_path.write_text("episode_index,shape,color\n2,rectangle,\n")  # empty cell: unknown
    assert main(["annotate", str(fresh_root), "--file", str(csv_path)]) == 0
    assert LeRobotDataset(fresh_root).concepts.get(2) == {"shape": "rectangle"}
    json_path = tmp_path / "c.json"
    json_path.write_text(json.dumps({"2": {"color": "blue"}, "0": {"color": "green"}}))
    assert main(["annotate", str(fresh_root), "--file", str(json_path)]) == 2  # 0 is red already
    assert main(["annotate", str(fresh_root), "--file", str(json_path), "--replace"]) == 0
    ann = LeRobotDataset(fresh_root).concepts
    assert ann.get(2) == {"shape": "rectangle", "color": "blue"} and ann.get(0)["color"] == "green"


def test_cli_interactive_prompt_from_stdin(fresh_root, monkeypatch, capsys):
    # only episode 2 is unannotated: answer shape by number, a bad colour, then colour by name
    monkeypatch.setattr("sys.stdin", io.StringIO("2\npurple\nblue\n"))
    assert main(["annotate", str(fresh_root), "--interactive"]) == 0
    out = capsys.readouterr().out
    assert "task: 'Pick up the blue rectangle'" in out and "first frame: " in out
    assert "unknown value 'purple'" in out
    frame_path = out.split("first frame: ")[1].split()[0]
    assert frame_path.endswith("episode_000002_scene.png")
    assert LeRobotDataset(fresh_root).concepts.get(2) == {"shape": "rectangle", "color": "blue"}


def test_cli_interactive_eof_keeps_partial_answers(fresh_root, monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO("cube\n"))  # stdin ends before the colour
    assert main(["annotate", str(fresh_root), "--interactive"]) == 0
    assert LeRobotDataset(fresh_root).concepts.get(2) == {"shape": "cube"}


def test_a_save_over_an_episode_another_process_changed_is_refused(fresh_root):
    mine = ConceptAnnotations.load(fresh_root, num_episodes=3)
    theirs = ConceptAnnotations.load(fresh_root, num_episodes=3)
    theirs.set(2, {"color": "blue"})
    theirs.save(fresh_root)
    written = (fresh_root / "meta/concepts.json").read_bytes()
    mine.set(2, {"color": "red"})
    with pytest.raises(ConcurrentEditError, match=r"episode 2 was changed by another process .*'color': 'blue'"):
        mine.save(fresh_root)
    assert (fresh_root / "meta/concepts.json").read_bytes() == written
    theirs.set(2, {"shape": "cube"})  # the last writer's own file: its next save goes through
    theirs.save(fresh_root)
    fresh = ConceptAnnotations(SCHEMA, num_episodes=3)  # made from scratch while a file exists
    fresh.set(0, {"color": "red"})  # episode 0 holds values there already
    with pytest.raises(ConcurrentEditError, match="episode 0"):
        fresh.save(fresh_root)


def test_writers_of_different_episodes_both_land_and_keep_each_others_values(fresh_root):
    a = ConceptAnnotations.load(fresh_root, num_episodes=3)
    b = ConceptAnnotations.load(fresh_root, num_episodes=3)
    before = ConceptAnnotations.load(fresh_root, num_episodes=3)
    a.set(2, {"color": "blue", "shape": "cube"})
    a.save(fresh_root)
    b.set(1, {"color": "green"}, replace=False)
    b.update({0: {"color": None}})  # a removal is a change too
    b.save(fresh_root)  # the file changed since b read it, but not episodes 0 or 1
    on_disk = ConceptAnnotations.load(fresh_root, num_episodes=3)
    assert on_disk.get(2) == {"color": "blue", "shape": "cube"}
    assert on_disk.get(1) == {**before.get(1), "color": "green"}
    assert "color" not in on_disk.get(0)
    assert b.get(2) == on_disk.get(2) and b.disk_version == on_disk.disk_version  # b now holds the file
    a.set(2, {"shape": "rectangle"})  # a's next save, again over b's write
    a.save(fresh_root)
    assert ConceptAnnotations.load(fresh_root, num_episodes=3).get(1) == on_disk.get(1)


def test_a_save_where_directories_cannot_be_locked_warns_and_still_refuses_conflicts(fresh_root, monkeypatch):
    def no_lock(fd, operation):  # NFS: flock is a write lock there, which a directory opened to read cannot take
        raise OSError(errno.EBADF, "Bad file descriptor")

    monkeypatch.setattr(dirlock.fcntl, "flock", no_lock)
    mine = ConceptAnnotations.load(fresh_root, num_episodes=3)
    theirs = ConceptAnnotations.load(fresh_root, num_episodes=3)
    theirs.set(2, {"color": "blue"})
    with pytest.warns(UserWarning, match="does not lock directories"):
        theirs.save(fresh_root)
    assert ConceptAnnotations.load(fresh_root, num_episodes=3).get(2)["color"] == "blue"
    mine.set(2, {"color": "red"})
    with pytest.warns(UserWarning), pytest.raises(ConcurrentEditError, match="episode 2"):
        mine.save(fresh_root)

    def broken(fd, operation):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(dirlock.fcntl, "flock", broken)
    with pytest.raises(OSError, match="Input/output error"):
        theirs.save(fresh_root)


def test_a_schema_changed_meanwhile_refuses_saves_made_against_the_old_one(fresh_root):
    from conceptact.data.annotate import parse_schema

    old = ConceptAnnotations.load(fresh_root, num_episodes=3)
    other = ConceptAnnotations.load(fresh_root, num_episodes=3)
    wider = parse_schema(class_specs=[f"{c.name}={','.join(c.values)}" for c in other.schema.classes] + ["size=s,l"])
    other.with_schema(wider).save(fresh_root)
    old.set(2, {"color": "red"})
    with pytest.raises(ConcurrentEditError, match="concept schema was changed"):
        old.save(fresh_root)
    assert ConceptAnnotations.load(fresh_root).schema == wider


def test_cli_interactive_keeps_what_another_process_saved_meanwhile(fresh_root, monkeypatch, capsys):
    """The web page (or an import) saving episode 0 while the prompt waits on episode 2: both survive."""
    answers = iter(["cube", "blue"])

    def read_line():
        other = ConceptAnnotations.load(fresh_root, num_episodes=3)
        other.set(0, {"color": "blue"})
        other.save(fresh_root)
        return next(answers, None)

    monkeypatch.setattr("conceptact.cli.annotate._read_line", read_line)
    assert main(["annotate", str(fresh_root), "--interactive"]) == 0
    ann = LeRobotDataset(fresh_root).concepts
    assert ann.get(2) == {"shape": "cube", "color": "blue"}
    assert ann.get(0) == {"shape": "cube", "color": "blue"}  # the other writer's change, not the prompt's copy


def test_cli_dry_run_writes_nothing(fresh_root, capsys):
    before = (fresh_root / "meta/concepts.json").read_bytes()
    assert main(["annotate", str(fresh_root), "--template", "Pick up the {color} {shape}", "--dry-run"]) == 0
    assert "would set concepts for 3 episode(s)" in capsys.readouterr().out
    assert (fresh_root / "meta/concepts.json").read_bytes() == before


def test_concepts_show_text_and_json(dataset_root, tmp_path, capsys):
    assert main(["concepts", "show", str(dataset_root), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["coverage"]["complete"] == 2 and info["coverage"]["none"] == 1
    assert info["counts"]["shape"] == {"cube": 1, "cylinder": 1, "rectangle": 0}
    assert main(["concepts", "show", str(dataset_root)]) == 0
    assert "shape  2/3 episodes  (cube 1, cylinder 1, rectangle 0)" in capsys.readouterr().out
    bare = make_dataset(tmp_path / "bare", lengths=(2,), concepts=False)
    assert main(["concepts", "show", str(bare)]) == 0
    assert "no concept annotations" in capsys.readouterr().out


def test_parse_schema_merges_class_flags(tmp_path):
    path = tmp_path / "schema.json"
    path.write_text(json.dumps({"color": ["red", "blue"], "zone": ["A", "B"]}))
    schema = parse_schema(path, ["zone=A,B,C", "shape=cube,cylinder"])
    assert schema.names == ["color", "zone", "shape"] and schema["zone"].values == ("A", "B", "C")
    with pytest.raises(ValueError, match="expected NAME=VALUE1"):
        parse_schema(None, ["oops"])
