"""Tokens and TLS: the token file's format and privacy, clients added while serving,
and the protocol over TLS with a certificate made for the test by ``openssl``."""

from __future__ import annotations

import os
import re
import shutil
import socket
import ssl
import stat
import subprocess

import pytest

from labbot_core.api.robot import FunctionRefused
from labbot_core.errors import InputError
from labbot_core.server import AuthFailed, ConnectionLost, RemoteClient, TokenFile
from labbot_core.server.tokens import new_token
from tests.test_server_support import START, Raw, served, wait_until

# -- the token file ---------------------------------------------------------------------


def test_generated_token_file_is_private_and_readable_back(tmp_path):
    tf = TokenFile.create(tmp_path / "sub" / "tokens")
    path = tmp_path / "sub" / "tokens"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert [(c.name, c.role) for c in tf.clients] == [("pcs", "pcs"), ("operator", "operator")]
    lines = [ln.split() for ln in path.read_text().splitlines() if not ln.startswith("#")]
    assert [ln[:2] for ln in lines] == [["pcs", "pcs"], ["operator", "operator"]]
    for _, _, token in lines:
        assert re.fullmatch(r"[A-Za-z0-9_-]{43}", token)
    assert lines[0][2] != lines[1][2]
    again = TokenFile.load(path)
    assert [(c.name, c.role, c.token) for c in again.clients] == [
        (c.name, c.role, c.token) for c in tf.clients]
    assert again.check(lines[1][2]).name == "operator"
    assert again.check(lines[1][2], "pcs") is None
    assert again.check("z" * 43) is None
    assert "token" not in repr(again.clients[0]).lower().replace("clienttoken", "")
    with pytest.raises(InputError, match="a token file is already there"):
        TokenFile.create(path)


def test_token_file_problems_name_their_lines(tmp_path):
    path = tmp_path / "tokens"
    good = new_token()
    path.write_text("\n".join([
        "# a comment",
        f"pcs pcs {good}",
        "operator operator",                       # 3: two fields
        f"anna admin {new_token()}",               # 4: role
        "bob operator short",                      # 5: token
        f"pcs operator {new_token()}",             # 6: name again
        f"carl operator {good}",                   # 7: token again
        f"dörte operator {new_token()}",           # 8: name characters
    ]) + "\n")
    os.chmod(path, 0o600)
    with pytest.raises(InputError) as exc:
        TokenFile.load(path)
    found = {(p.line, p.message.split(":")[0]) for p in exc.value.problems}
    assert {(3, "expected NAME ROLE TOKEN, got 2 field(s)"), (4, "role 'admin'"),
            (5, "token"), (6, "client 'pcs' again (first on line 2)"),
            (7, "the same token as line 2"), (8, "client name 'dörte'")} <= found
    assert all(p.file == str(path) for p in exc.value.problems)


def test_a_token_file_others_may_read_is_refused(tmp_path):
    TokenFile.create(tmp_path / "tokens")
    os.chmod(tmp_path / "tokens", 0o644)
    with pytest.raises(InputError, match=r"mode 0644\); make it private: chmod 600"):
        TokenFile.load(tmp_path / "tokens")
    assert TokenFile.load(tmp_path / "tokens", private=False).clients   # a client may read


@pytest.fixture(scope="module")
def plain_lab(tmp_path_factory):
    with served(tmp_path_factory.mktemp("plain")) as s:
        yield s


def test_a_client_added_while_serving_can_connect(plain_lab):
    lab = plain_lab
    with pytest.raises(AuthFailed):
        RemoteClient(*lab.address, "q" * 43, who="lab-display")
    client = TokenFile.load(lab.tmp / "tokens").add("lab-display", "observer")
    assert stat.S_IMODE((lab.tmp / "tokens").stat().st_mode) == 0o600
    with RemoteClient(*lab.address, client.token, who="lab-display") as c:
        assert c.hello["role"] == "observer"
        assert c.attributes() == START
    with pytest.raises(InputError, match="there is a client 'lab-display' already"):
        TokenFile.load(lab.tmp / "tokens").add("lab-display", "operator")


# -- TLS -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cert(tmp_path_factory):
    if shutil.which("openssl") is None:
        pytest.skip("the openssl command is not installed: no certificate for the TLS tests")
    d = tmp_path_factory.mktemp("tls")
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
                    "-subj", "/CN=labbot-test", "-addext",
                    "subjectAltName=IP:127.0.0.1,DNS:localhost",
                    "-keyout", str(d / "key.pem"), "-out", str(d / "cert.pem")],
                   check=True, capture_output=True)
    return d / "cert.pem", d / "key.pem"


@pytest.fixture(scope="module")
def tls_lab(tmp_path_factory, cert):
    with served(tmp_path_factory.mktemp("tlslab"), tls_cert=cert[0], tls_key=cert[1]) as s:
        yield s


def test_tls_session_with_a_generated_certificate(tls_lab, cert):
    host, port = tls_lab.address
    with RemoteClient(host, port, tls_lab.token("anna"), who="anna", tls=True,
                      cafile=str(cert[0])) as c:
        assert c.hello["tls"] is True
        assert c.status()["attributes"] == START
        poses = c.subscribe(["pose"])
        ev = poses.get(5.0)          # the reader thread decrypts notifications too
        assert ev is not None and ev["kind"] == "pose"
        name = "X" * 60000           # a request and an answer of several TLS records
        with pytest.raises(FunctionRefused, match=f"unknown function '{name}'"):
            c.call(name)
        poses.close()


def test_tls_refusals(tls_lab, cert):
    host, port = tls_lab.address
    with pytest.raises(ConnectionLost, match="certificate is not trusted"):
        RemoteClient(host, port, tls_lab.token("anna"), who="anna", tls=True)
    # plain text to the TLS port: no JSON-RPC answer, the connection is closed
    with Raw((host, port)) as r:
        r.send({"jsonrpc": "2.0", "id": 1, "method": "ping"})
        assert r.closed_by_server(10.0)
        assert b"jsonrpc" not in r.buf
    # a wrong token over TLS: refused like over TCP
    ctx = ssl.create_default_context(cafile=str(cert[0]))
    with socket.create_connection((host, port), timeout=5) as raw, \
            ctx.wrap_socket(raw, server_hostname=host) as s:
        s.sendall(b'{"jsonrpc":"2.0","id":1,"method":"hello","params":'
                  b'{"client":"anna","token":"' + b"w" * 43 + b'"}}\n')
        answer = s.recv(4096)
        assert b'"code":-32002' in answer


def test_tls_client_to_a_plain_daemon_is_told(plain_lab):
    host, port = plain_lab.address
    with pytest.raises(ConnectionLost, match=r"TLS to 127\.0\.0\.1"):
        RemoteClient(host, port, plain_lab.token("anna"), who="anna", tls=True, timeout=3.0)
    wait_until(lambda: not plain_lab.server.connections, 5.0, "the server to drop it")
