"""The annotation page's JSON API and video route, against small datasets on disk."""

from __future__ import annotations

import hashlib
import json
import os
import select
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pyarrow.parquet as pq
import pytest
from starlette.testclient import TestClient

from conceptact.annotator.app import bind, create_app
from conceptact.annotator.store import AnnotationStore
from conceptact.cli.main import main
from conceptact.data import LeRobotDataset
from conceptact.data.annotate import parse_schema
from conceptact.data.concepts_io import ConceptAnnotations, episode_version
from conceptact.data.format import CONCEPTS_PATH, INFO_PATH
from tests.annotator.conftest import TEMPLATE
from tests.data.conftest import make_dataset


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:20]


@pytest.fixture
def client(store) -> TestClient:
    return TestClient(create_app(store), base_url="http://127.0.0.1")


def test_list_reports_schema_states_coverage_and_version(client, annotated):
    data = client.get("/api/dataset").json()
    assert [c["name"] for c in data["schema"]] == ["shape", "color"]
    assert data["schema"][0]["values"] == ["cube", "cylinder", "rectangle"]
    assert data["version"] == digest(annotated / CONCEPTS_PATH)
    assert [e["state"] for e in data["episodes"]] == ["complete", "complete", "none"]
    assert [e["version"] for e in data["episodes"]] == [episode_version(e["values"]) for e in data["episodes"]]
    assert data["episodes"][1]["values"] == {"shape": "cylinder", "color": "green"}
    assert data["episodes"][1]["task"] == "Pick up the green cylinder"
    assert [e["length"] for e in data["episodes"]] == [30, 40, 25]
    assert data["coverage"]["complete"] == 2 and data["coverage"]["none"] == 1
    assert data["cameras"] == ["observation.images.scene", "observation.images.wrist"]


def test_get_gives_each_cameras_window_inside_the_shared_file(client, annotated):
    ds = LeRobotDataset(annotated, check_videos=False)
    meta = pq.read_table(annotated / "meta/episodes/chunk-000/file-000.parquet").to_pylist()[1]
    ep = client.get("/api/episodes/1").json()
    assert ep["duration"] == pytest.approx(4.0)
    assert [v["camera"] for v in ep["videos"]] == ds.camera_keys
    for video in ep["videos"]:
        path, _ = ds.video_location(1, video["camera"])
        assert video["start"] == pytest.approx(3.0)  # after episode 0's 30 frames
        assert video["start"] == pytest.approx(meta[f"videos/{video['camera']}/from_timestamp"])
        assert video["end"] == pytest.approx(meta[f"videos/{video['camera']}/to_timestamp"])
        whole = client.get(video["url"])
        assert whole.status_code == 200 and whole.content == path.read_bytes()
        part = client.get(video["url"], headers={"Range": "bytes=100-199"})  # what a seeking <video> asks
        assert part.status_code == 206 and part.content == path.read_bytes()[100:200]
        assert part.headers["content-type"] == "video/mp4"
    assert client.get("/videos/99").status_code == 404


def test_set_saves_atomically_with_backup_and_new_version(client, annotated):
    path = annotated / CONCEPTS_PATH
    before = path.read_bytes()
    version = client.get("/api/episodes/2").json()["version"]
    r = client.put("/api/episodes/2", json={"values": {"color": "blue"}, "version": version})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["episode"]["state"] == "partial" and body["episode"]["values"] == {"color": "blue"}
    assert body["version"] == body["episode"]["version"] == episode_version({"color": "blue"}) != version
    assert body["file_version"] == digest(path)
    assert body["coverage"]["partial"] == 1 and body["states"] == ["complete", "complete", "partial"]
    assert ConceptAnnotations.load(annotated).get(2) == {"color": "blue"}
    assert path.with_name("concepts.json.bak").read_bytes() == before
    # null marks a class unknown (removes it); each episode's save carries that episode's version
    one = client.get("/api/episodes/1").json()["version"]
    r = client.put("/api/episodes/1", json={"values": {"shape": None}, "version": one})
    assert r.status_code == 200, r.text
    assert ConceptAnnotations.load(annotated).get(1) == {"color": "green"}
    assert client.get("/api/episodes/1").json()["state"] == "partial"


def test_two_annotators_on_different_episodes_both_save(client, annotated):
    """Each saves its own episode with the version its own last save returned: none refused, both kept."""
    versions = {e: client.get(f"/api/episodes/{e}").json()["version"] for e in (0, 2)}
    for value in ("red", "green", "blue"):
        for ep in (0, 2):
            r = client.put(f"/api/episodes/{ep}", json={"values": {"color": value}, "version": versions[ep]})
            assert r.status_code == 200, r.text
            versions[ep] = r.json()["version"]
    on_disk = ConceptAnnotations.load(annotated)
    assert on_disk.get(0)["color"] == on_disk.get(2)["color"] == "blue"
    assert on_disk.get(0)["shape"] == "cube"  # what episode 0 held before


def test_two_annotators_on_one_episode_from_one_version_one_wins(client, annotated):
    version = client.get("/api/episodes/2").json()["version"]
    first = client.put("/api/episodes/2", json={"values": {"color": "red"}, "version": version})
    second = client.put("/api/episodes/2", json={"values": {"color": "blue"}, "version": version})
    assert (first.status_code, second.status_code) == (200, 409)
    assert "episode 2" in second.json()["error"] and "'red'" in second.json()["error"]
    assert ConceptAnnotations.load(annotated).get(2) == {"color": "red"}


def test_a_cli_import_beside_a_live_page_keeps_the_pages_picks(client, annotated, tmp_path):
    from conceptact.cli.main import main

    version = client.get("/api/episodes/2").json()["version"]
    assert client.put("/api/episodes/2", json={"values": {"color": "blue"}, "version": version}).status_code == 200
    csv = tmp_path / "labels.csv"
    csv.write_text("episode_index,shape,color\n0,rectangle,red\n")
    assert main(["annotate", str(annotated), "--file", str(csv), "--replace"]) == 0
    ann = ConceptAnnotations.load(annotated)
    assert ann.get(2) == {"color": "blue"} and ann.get(0) == {"shape": "rectangle", "color": "red"}
    page_version = client.get("/api/episodes/1").json()["version"]
    stale = ConceptAnnotations.load(annotated, num_episodes=3)  # an import that read before the next pick
    assert client.put("/api/episodes/1", json={"values": {"color": "blue"}, "version": page_version}).status_code == 200
    stale.set(0, {"color": "green"})
    stale.save(annotated)  # another episode: lands, and the page's pick on episode 1 stays
    ann = ConceptAnnotations.load(annotated)
    assert ann.get(1)["color"] == "blue" and ann.get(0)["color"] == "green"


@pytest.mark.parametrize(
    ("values", "needle"),
    [
        ({"color": "purple"}, "'purple'"),
        ({"colour": "red"}, "'colour'"),
        ({}, "values"),
        ("red", "values"),
    ],
)
def test_bad_values_are_400_naming_them_and_write_nothing(client, annotated, values, needle):
    path = annotated / CONCEPTS_PATH
    before = path.read_bytes()
    version = client.get("/api/episodes/2").json()["version"]
    r = client.put("/api/episodes/2", json={"values": values, "version": version})
    assert r.status_code == 400
    assert needle in r.json()["error"]
    assert path.read_bytes() == before
    assert not path.with_name("concepts.json.bak").exists()


def test_missing_episode_and_bad_bodies(client):
    version = client.get("/api/dataset").json()["version"]
    assert client.get("/api/episodes/3").status_code == 404
    assert "0..2" in client.get("/api/episodes/3").json()["error"]
    assert client.get("/api/episodes/x").status_code == 404
    assert client.get("/api/episodes/%C2%B2").status_code == 404  # "²" is a digit to str.isdigit
    assert client.put("/api/episodes/0", json={"values": {"color": "red"}, "version": None}).status_code == 400
    assert client.put("/api/episodes/7", json={"values": {"color": "red"}, "version": version}).status_code == 404
    assert client.put("/api/episodes/0", content=b"{not json").status_code == 400
    assert client.put("/api/episodes/0", json={"values": {"color": "red"}}).status_code == 400


def test_episode_changed_by_another_process_is_a_409_and_keeps_its_content(client, annotated):
    path = annotated / CONCEPTS_PATH
    version = client.get("/api/episodes/2").json()["version"]
    others = client.get("/api/episodes/0").json()["version"]
    other = ConceptAnnotations.load(annotated, num_episodes=3)  # e.g. `conceptact annotate --file` meanwhile
    other.set(2, {"shape": "cube"})
    other.save(annotated)
    theirs = path.read_bytes()
    r = client.put("/api/episodes/2", json={"values": {"shape": "rectangle"}, "version": version})
    assert r.status_code == 409 and r.json()["conflict"] is True
    assert "episode 2 was changed" in r.json()["error"] and "not saved" in r.json()["error"]
    assert "'cube'" in r.json()["error"]  # what it holds now
    assert path.read_bytes() == theirs
    # after a reload the page sees their value and may change it
    fresh = client.get("/api/dataset").json()
    assert fresh["episodes"][2]["values"] == {"shape": "cube"}
    again = fresh["episodes"][2]["version"]
    r = client.put("/api/episodes/2", json={"values": {"shape": "rectangle"}, "version": again})
    assert r.status_code == 200
    # a page holding episode 0's version from before is not refused: nobody touched episode 0
    assert client.put("/api/episodes/0", json={"values": {"color": "red"}, "version": others}).status_code == 200


def test_dataset_rewritten_on_disk_is_a_409(client, annotated):
    info = annotated / INFO_PATH
    data = json.loads(info.read_text())
    data["robot_type"] = "so101"
    info.write_text(json.dumps(data))
    r = client.get("/api/dataset")
    assert r.status_code == 409 and "info.json changed on disk" in r.json()["error"]
    version = episode_version({})
    assert client.put("/api/episodes/2", json={"values": {"shape": "cube"}, "version": version}).status_code == 409


def test_schema_changed_or_file_broken_by_another_process_is_a_409(client, annotated):
    path = annotated / CONCEPTS_PATH
    original = json.loads(path.read_text())
    path.write_text("{broken")
    r = client.get("/api/dataset")
    assert r.status_code == 409 and "invalid JSON" in r.json()["error"]
    original["schema"].append({"name": "target", "values": ["A", "B"]})
    path.write_text(json.dumps(original))
    r = client.get("/api/episodes/0")
    assert r.status_code == 409 and "schema was changed" in r.json()["error"]


def test_template_values_are_suggestions_not_writes(tmp_path):
    root = make_dataset(tmp_path / "sort", lengths=(5, 5, 5), concepts=False)
    schema = parse_schema(class_specs=["color=red,green,blue", "shape=cube,cylinder,rectangle"])
    store = AnnotationStore.open(root, ConceptAnnotations(schema, num_episodes=3), template=TEMPLATE)
    data = TestClient(create_app(store), base_url="http://127.0.0.1").get("/api/dataset").json()
    assert [e["suggestion"] for e in data["episodes"]] == [
        {"color": "red", "shape": "cube"},
        {"color": "green", "shape": "cylinder"},
        {"color": "blue", "shape": "rectangle"},
    ]
    assert all(e["state"] == "none" for e in data["episodes"])
    assert ConceptAnnotations.load(root).episodes == []  # the schema is stored, no value is


def test_other_host_headers_are_refused(store):
    """A page on another site reaching 127.0.0.1 through DNS rebinding sends its own Host: refused."""
    client = TestClient(create_app(store), base_url="http://127.0.0.1")
    assert client.get("/api/dataset").status_code == 200
    assert client.get("/api/dataset", headers={"Host": "localhost:8765"}).status_code == 200
    assert client.get("/api/dataset", headers={"Host": "evil.example:8765"}).status_code == 400
    assert TestClient(create_app(store, ["*"])).get("/api/dataset").status_code == 200  # --host 0.0.0.0


def test_a_video_path_outside_the_dataset_is_refused(annotated):
    info = annotated / INFO_PATH
    data = json.loads(info.read_text())
    data["video_path"] = "../../" + data["video_path"]
    info.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="lies outside the dataset"):
        AnnotationStore.open(annotated, None)


def test_v21_datasets_serve_one_file_per_episode(tmp_path):
    from tests.data.test_legacy import write_v21

    root = write_v21(tmp_path / "legacy")
    ann = ConceptAnnotations(parse_schema(class_specs=["color=red,green"]), num_episodes=2)
    client = TestClient(create_app(AnnotationStore.open(root, ann)), base_url="http://127.0.0.1")
    first, second = (client.get(f"/api/episodes/{e}").json()["videos"] for e in (0, 1))
    assert all(v["start"] == 0 for v in first + second)
    assert {v["url"] for v in first}.isdisjoint(v["url"] for v in second)  # a file per episode and camera
    assert client.get(second[0]["url"], headers={"Range": "bytes=0-9"}).status_code == 206


def test_page_and_its_assets_are_served(client):
    page = client.get("/")
    assert page.status_code == 200 and 'src="/static/annotator.js"' in page.text
    assert "pick(" in client.get("/static/annotator.js").text
    assert client.get("/static/annotator.css").status_code == 200


# --- the CLI -----------------------------------------------------------------------------------------------------
def test_cli_web_refuses_without_schema_and_with_other_sources(tmp_path, capsys):
    root = make_dataset(tmp_path / "sort", lengths=(3,), concepts=False)
    assert main(["annotate", str(root), "--web", "--port", "0"]) == 2
    assert "no concept schema" in capsys.readouterr().err
    assert main(["annotate", str(root), "--web", "--interactive"]) == 2
    assert "cannot be combined" in capsys.readouterr().err
    assert main(["annotate", str(root)]) == 2
    assert "--web" in capsys.readouterr().err
    assert main(["annotate", str(root), "--web", "--template", "Pick up the {colour} {shape}", "--class", "x=a,b"]) == 2
    assert "placeholder(s) ['colour', 'shape']" in capsys.readouterr().err


def test_cli_web_refuses_a_port_in_use_before_writing_anything(annotated, capsys):
    before = (annotated / CONCEPTS_PATH).read_bytes()
    sock = bind("127.0.0.1", 0)
    try:
        port = sock.getsockname()[1]
        # a new class would be stored when the page starts: a busy port must leave the file as it was
        assert main(["annotate", str(annotated), "--web", "--port", str(port), "--class", "target=A,B"]) == 2
        err = capsys.readouterr().err
        assert f"127.0.0.1:{port}" in err and "--port" in err
        assert (annotated / CONCEPTS_PATH).read_bytes() == before
    finally:
        sock.close()
    for bad in ("70000", "-1", "http"):
        with pytest.raises(SystemExit):
            main(["annotate", str(annotated), "--web", "--port", bad])
        assert "not a port number" in capsys.readouterr().err


def test_cli_web_serves_the_dataset(tmp_path):
    """`conceptact annotate DS --web --template T` in its own process: schema inferred, URL printed, API live."""
    root = make_dataset(tmp_path / "sort", lengths=(4, 4, 4), concepts=False)
    cmd = [sys.executable, "-m", "conceptact.cli.main", "annotate", str(root), "--web", "--port", "0"]
    proc = subprocess.Popen(
        [*cmd, "--template", TEMPLATE], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ
    )
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 120)
        assert ready, "the annotator printed nothing for 120 s"
        line = proc.stdout.readline()
        assert "at http://127.0.0.1:" in line, line
        url = line.split(" at ")[1].split()[0]
        for _ in range(100):
            try:
                data = json.load(urllib.request.urlopen(url + "api/dataset", timeout=5))
                break
            except OSError:
                time.sleep(0.05)
        assert [c["name"] for c in data["schema"]] == ["color", "shape"]
        assert data["episodes"][1]["suggestion"] == {"color": "green", "shape": "cylinder"}
        assert ConceptAnnotations.load(root).schema.names == ["color", "shape"]
        proc.send_signal(signal.SIGINT)  # Ctrl-C: a clean stop with a summary, no traceback
        out, _ = proc.communicate(timeout=120)
        assert proc.returncode == 0, out
        assert "stopped: 0/3 complete" in out and "Traceback" not in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_token_gates_every_request_and_is_set_as_a_cookie_on_first_visit(store, annotated):
    path = annotated / CONCEPTS_PATH
    before = path.read_bytes()
    app = create_app(store, ["*"], token="s3cret-token")
    stranger = TestClient(app, base_url="http://192.0.2.7")
    for method, url in (("GET", "/"), ("GET", "/api/dataset"), ("GET", "/videos/0"), ("GET", "/?token=wrong")):
        r = stranger.request(method, url)
        assert r.status_code == 403 and "token" in r.json()["error"], url
    r = stranger.put("/api/episodes/2", json={"values": {"color": "red"}, "version": episode_version({})})
    assert r.status_code == 403 and path.read_bytes() == before
    annotator = TestClient(app, base_url="http://192.0.2.7")
    first = annotator.get("/?token=s3cret-token")  # the URL the CLI prints
    assert first.status_code == 200 and "conceptact_token=s3cret-token" in first.headers["set-cookie"]
    assert "HttpOnly" in first.headers["set-cookie"]
    assert annotator.get("/api/dataset").status_code == 200  # the cookie from now on
    assert annotator.get("/videos/0").status_code == 200
    assert (
        annotator.put("/api/episodes/2", json={"values": {"color": "red"}, "version": episode_version({})}).status_code
        == 200
    )
    # without a token (localhost): served as before
    assert TestClient(create_app(store), base_url="http://127.0.0.1").get("/api/dataset").status_code == 200


def _start_web(root, *extra) -> tuple[subprocess.Popen, list[str]]:
    """`conceptact annotate ROOT --web --port 0 ...` in its own process, and what it printed before serving."""
    cmd = [sys.executable, "-m", "conceptact.cli.main", "annotate", str(root), "--web", "--port", "0", *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ)
    lines = []  # read line by line (select() would miss lines already in the pipe's Python buffer)
    while not any(line.startswith(("listening", "warning")) for line in lines):
        lines.append(proc.stdout.readline())
        assert lines[-1], f"the annotator exited: {lines}"
    return proc, lines


def _get(url: str) -> int:
    for _ in range(100):
        try:
            return urllib.request.urlopen(url, timeout=5).status
        except urllib.error.HTTPError as err:
            return err.code
        except OSError:
            time.sleep(0.05)
    raise AssertionError(f"{url}: no answer")


def test_cli_beyond_localhost_prints_a_token_url_and_refuses_requests_without_it(tmp_path):
    root = make_dataset(tmp_path / "sort", lengths=(4, 4, 4))
    proc, lines = _start_web(root, "--host", "0.0.0.0")
    try:
        url = next(line for line in lines if " at http://" in line).split(" at ")[1].split()[0]
        port, token = url.split(":")[2].split("/")[0], url.split("?token=")[1]
        assert len(token) >= 24
        base = f"http://127.0.0.1:{port}/"
        assert _get(base + "api/dataset") == 403
        assert _get(base + f"api/dataset?token={token}") == 200
    finally:
        proc.kill()
        proc.wait()
    proc, lines = _start_web(root, "--host", "0.0.0.0", "--no-token")
    try:
        assert "without a token" in lines[-1]
        url = next(line for line in lines if " at http://" in line).split(" at ")[1].split()[0]
        assert "token" not in url and _get(f"http://127.0.0.1:{url.split(':')[2].split('/')[0]}/api/dataset") == 200
    finally:
        proc.kill()
        proc.wait()
