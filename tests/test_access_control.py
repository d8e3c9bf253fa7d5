"""Access control over real Zenoh sessions: user/password authentication and TLS.

The fleet's session listens with a credentials dictionary (or a TLS certificate); a peer with
the credentials (or the CA) gets its messages through, a peer without them is refused: it never
becomes a peer of the fleet's session and its publishes never reach the fleet's subscriber.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest

from alecsys_net.testing import free_port
from alecsys_net.transport import Subscription
from alecsys_net.zenoh_transport import ZenohConfig, ZenohTransport

pytestmark = pytest.mark.zenoh

KEY = "alecsys/secure/cs/down/0"
REFUSAL_WAIT = 1.0
"""Seconds an intruder is given to connect and publish (a legitimate peer needs ~0.1 s)."""


def peers(t: ZenohTransport) -> int:
    return len(list(t._session.info.peers_zid()))


def delivered(sender: ZenohTransport, sub: Subscription, seconds: float) -> bool:
    """Publish repeatedly for up to ``seconds``; did anything arrive?"""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        sender.publish(KEY, b"hello")
        if sub.recv(timeout=0.05) is not None:
            return True
    return False


def test_usrpwd_refuses_peers_without_the_credentials(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("fleet:s3cret\n")
    ep = f"tcp/127.0.0.1:{free_port()}"
    fleet_cfg = ZenohConfig(listen=(ep,), usrpwd_dictionary_file=str(users),
                            user="fleet", password="s3cret")
    with ZenohTransport(fleet_cfg) as fleet:
        sub = fleet.subscribe(KEY)
        for name, user, password in (("no credentials", None, None),
                                     ("wrong password", "fleet", "guess"),
                                     ("unknown user", "mallory", "s3cret")):
            with ZenohTransport(ZenohConfig(connect=(ep,), user=user,
                                            password=password)) as intruder:
                assert not delivered(intruder, sub, REFUSAL_WAIT), name
                assert peers(fleet) == 0, f"{name}: the intruder joined"
        with ZenohTransport(ZenohConfig(connect=(ep,), user="fleet",
                                        password="s3cret")) as member:
            assert delivered(member, sub, 10.0), "the legitimate peer was refused"
            assert peers(fleet) == 1


def _certificates(d: Path) -> tuple[Path, Path, Path, Path]:
    """A throwaway CA and a server certificate for localhost/127.0.0.1 signed by it, plus a
    second, unrelated CA (what an intruder trusts)."""
    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=d)

    for ca in ("ca", "other-ca"):
        run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj",
            f"/CN=alecsys test {ca}", "-keyout", f"{ca}.key", "-out", f"{ca}.pem")
    run("req", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=localhost",
        "-keyout", "server.key", "-out", "server.csr")
    (d / "san.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    run("x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
        "-CAcreateserial", "-days", "1", "-extfile", "san.ext", "-out", "server.pem")
    return d / "ca.pem", d / "server.pem", d / "server.key", d / "other-ca.pem"


@pytest.mark.skipif(shutil.which("openssl") is None,
                    reason="openssl not installed (needed to make a throwaway CA)")
def test_tls_refuses_peers_that_do_not_trust_the_fleet(tmp_path: Path) -> None:
    ca, cert, key, other_ca = _certificates(tmp_path)
    port = free_port()
    fleet_cfg = ZenohConfig(listen=(f"tls/localhost:{port}",), tls_root_ca_certificate=str(ca),
                            tls_listen_certificate=str(cert), tls_listen_private_key=str(key))
    with ZenohTransport(fleet_cfg) as fleet:
        sub = fleet.subscribe(KEY)
        for name, endpoint, root in (("plain tcp to the TLS port", f"tcp/127.0.0.1:{port}",
                                      None),
                                     ("another CA", f"tls/localhost:{port}", str(other_ca))):
            with ZenohTransport(ZenohConfig(connect=(endpoint,),
                                            tls_root_ca_certificate=root)) as intruder:
                assert not delivered(intruder, sub, REFUSAL_WAIT), name
                assert peers(fleet) == 0, f"{name}: the intruder joined"
        with ZenohTransport(ZenohConfig(connect=(f"tls/localhost:{port}",),
                                        tls_root_ca_certificate=str(ca))) as member:
            assert delivered(member, sub, 10.0), "the legitimate TLS peer was refused"
            assert peers(fleet) == 1
