"""The viewer's server over real sockets: HTTP and WebSocket on loopback, UDP TUIO in.

Clients are the `websockets` library's own synchronous client and the standard library's
``http.client`` (which sends a path exactly as written, ``..`` included).
"""

from __future__ import annotations

import http.client
import json
import socket
import time

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from pwb.output.tuio import Pointer3D, TuioEncoder, TuioObject, encode_mesh
from pwb.view.server import ViewError, ViewServer, check_three, parse_hostport


def get(srv, path, headers=None):
    c = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=5)
    c.request("GET", path, headers=headers or {})
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, dict(r.getheaders()), body


def ws_url(srv, token=None):
    return f"ws://127.0.0.1:{srv.port}/ws" + (f"?token={token}" if token else "")


def recv_json(ws, timeout=5.0):
    return json.loads(ws.recv(timeout=timeout))


def recv_until(ws, pred, timeout=5.0):
    end = time.monotonic() + timeout
    while True:
        msg = recv_json(ws, max(end - time.monotonic(), 0.01))
        if pred(msg):
            return msg


@pytest.fixture
def server(hello):
    with ViewServer(hello, port=0) as srv:
        yield srv


def test_page_files_and_path_traversal(server):
    st, h, body = get(server, "/")
    assert st == 200 and h["Content-Type"].startswith("text/html") and b"view.js" in body
    csp = h["Content-Security-Policy"]
    assert "script-src 'self' 'sha256-" in csp and "unsafe" not in csp
    assert get(server, "/static/view.js")[0] == 200
    st, h, _ = get(server, "/static/vendor/three/build/three.module.js")
    assert st == 200 and h["Content-Type"].startswith("text/javascript")
    for bad in ("/static/../server.py", "/static/%2e%2e/server.py", "/../../../etc/passwd",
                "/static/..%2f..%2fserver.py", "/static//etc/passwd", "/mesh/../x.glb",
                "/mesh/1.glb", "/static/vendor/three/.version", "/etc/passwd"):
        st, _, body = get(server, bad)
        assert st == 404, bad
        assert b"root:" not in body and b"import" not in body


def test_late_and_several_browsers_see_the_desk(server, rig, mesh_file):
    port = server.listen_tuio("127.0.0.1", 0)
    enc = TuioEncoder.from_rig(rig)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with connect(ws_url(server)) as early:
        assert recv_json(early)["type"] == "hello"
        for dg in enc.update(0.0, objects=[TuioObject(3, 0, 0.25, -0.2, 0.0)],
                             pointers=[Pointer3D(1, (0.1, -0.4, 0.3), (0.0, 1.0, -1.0))]):
            tx.sendto(dg, ("127.0.0.1", port))
        tx.sendto(encode_mesh(3, str(mesh_file)), ("127.0.0.1", port))
        first = recv_until(early, lambda m: m["objects"] and m["pointers"] and m["meshes"])
        assert first["objects"][0]["name"] == "cone"
        # a browser that joins now gets hello and the current desk at once
        with connect(ws_url(server)) as late:
            hello = recv_json(late)
            assert hello["type"] == "hello" and hello["desk"]["width"] == rig.desk.width
            now = recv_json(late)
            assert now["objects"] == first["objects"] and now["meshes"] == first["meshes"]
            assert server.browsers == 2
            st, h, body = get(server, now["meshes"]["3"]["url"])
            assert st == 200 and body[:4] == b"glTF" and h["Content-Type"] == "model/gltf-binary"
    tx.close()


def test_read_only_and_limits(hello):
    with ViewServer(hello, port=0, max_connections=2) as srv:
        with connect(ws_url(srv)) as a, connect(ws_url(srv)) as b:
            recv_json(a)
            with pytest.raises(InvalidStatus) as e:
                connect(ws_url(srv), open_timeout=5)
            assert e.value.response.status_code == 503
            a.send("set mode capture")        # the page sends nothing; a browser that does
            with pytest.raises(ConnectionClosed) as closed:  # is disconnected
                while True:
                    a.recv(timeout=5)
            assert closed.value.rcvd.code == 1008
            recv_json(b)
            b.send("x" * 4096)                # over the 1 KiB message limit
            with pytest.raises(ConnectionClosed) as closed:
                while True:
                    b.recv(timeout=5)
            assert closed.value.rcvd.code == 1009
        assert srv.state.mode == "unknown"    # nothing a browser sent changed anything


def test_token_off_loopback(hello, mesh_file):
    with ViewServer(hello, host="0.0.0.0", port=0) as srv:
        assert srv.token and srv.url.endswith(f"?token={srv.token}")
        srv.submit(srv.state.add_mesh, 3, mesh_file)
        time.sleep(0.2)
        for path in ("/", "/static/view.js", "/mesh/3.glb", "/state"):
            assert get(srv, path)[0] == 403, path
            assert get(srv, path + "?token=wrong")[0] == 403, path
        st, h, _ = get(srv, f"/?token={srv.token}")
        assert st == 200 and "HttpOnly" in h["Set-Cookie"] and "SameSite=Strict" in h["Set-Cookie"]
        cookie = {"Cookie": h["Set-Cookie"].split(";")[0]}
        assert get(srv, "/mesh/3.glb", cookie)[0] == 200       # the page's later requests
        assert get(srv, "/static/view.js", {"Cookie": "pwb_view=nope"})[0] == 403
        with pytest.raises(InvalidStatus) as e:
            connect(ws_url(srv, "wrong"), open_timeout=5)
        assert e.value.response.status_code == 403
        with connect(ws_url(srv, srv.token)) as ws:
            assert recv_json(ws)["type"] == "hello"


def test_loopback_refuses_other_hosts_and_sites(server):
    assert get(server, "/", {"Host": "evil.example:80"})[0] == 403     # DNS rebinding
    assert get(server, "/", {"Host": f"localhost:{server.port}"})[0] == 200
    with pytest.raises(InvalidStatus) as e:
        connect(ws_url(server), origin="http://evil.example", open_timeout=5)
    assert e.value.response.status_code == 403
    with connect(ws_url(server), origin=f"http://127.0.0.1:{server.port}") as ws:
        assert recv_json(ws)["type"] == "hello"


def test_live_feed_from_another_thread(server):
    import threading

    feed = server.live_feed()
    with connect(ws_url(server)) as ws:
        recv_json(ws)
        th = threading.Thread(target=feed.frame, args=(1.0, "object", {"objects": [
            TuioObject(9, 1, -0.1, 0.2, 1.0)]}, 1.5))
        th.start()
        th.join()
        msg = recv_until(ws, lambda m: m["objects"])
    assert msg["mode"] == "object" and not msg["mode_inferred"]
    assert msg["objects"][0] == {"id": 9, "class": 1, "name": "l_block", "x": -0.1, "y": 0.2,
                                 "a": 1.0}


def test_errors_name_the_fix(hello, tmp_path):
    with ViewServer(hello, port=0) as srv:
        with pytest.raises(ViewError, match="--port"):
            ViewServer(hello, port=srv.port).start()
    with pytest.raises(ViewError, match="scripts/setup.sh"):
        check_three(tmp_path)
    with pytest.raises(ViewError, match="HOST:PORT"):
        parse_hostport("localhost:http")


def test_pwb_view_command_mirrors_tuio(rig, tmp_path):
    import subprocess
    import sys
    import urllib.request

    from view_support import free_udp_port

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    tuio = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "pwb", "view", "--port", str(port), "--tuio",
                             str(tuio), "--calibration", str(tmp_path), "--duration", "20"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith(f"live view: http://127.0.0.1:{port}/"), line + proc.stderr.read()
        enc = TuioEncoder.from_rig(rig)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for dg in enc.update(0.0, objects=[TuioObject(2, 0, -0.1, 0.3, 0.0)]):
                tx.sendto(dg, ("127.0.0.1", tuio))
        end = time.monotonic() + 5
        while True:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/state", timeout=5) as r:
                st = json.loads(r.read())
            if st and st["objects"]:
                break
            assert time.monotonic() < end, st
            time.sleep(0.1)
        assert st["objects"][0]["name"] == "class 0"      # no library in that folder
        assert st["objects"][0]["x"] == pytest.approx(-0.1, abs=1e-6)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert proc.returncode == 0
