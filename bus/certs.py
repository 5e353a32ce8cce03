"""TLS for a deployment that spans hosts: a certificate authority of its own and a
certificate per host, made with the openssl command line (no Python crypto dependency).

`tabletalk certs init` makes the CA (``ca.pem``, ``ca.key``) in the certificates folder;
`tabletalk certs issue NAME --host H …` makes a folder for one host, ``ca.pem``,
``host.pem`` and ``host.key``, which that host names with ``TABLETALK_CERTS``. Every
process whose router endpoint is ``tls/…`` then speaks mutual TLS: the router shows its
host certificate and accepts only clients showing one the same CA signed, on top of the
deployment's credentials (bus.credentials).
"""

from __future__ import annotations

import ipaddress
import os
import shutil
import socket
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import platformdirs

CERTS_ENV = "TABLETALK_CERTS"
CA_CERT, CA_KEY = "ca.pem", "ca.key"
HOST_CERT, HOST_KEY = "host.pem", "host.key"
DAYS = 825  # the longest validity TLS clients accept for a leaf certificate
CURVE = "prime256v1"
LOOPBACK_NAMES = frozenset({"localhost", "ip6-localhost", "ip6-loopback"})


class CertsError(ValueError):
    """A CA or host certificate is missing, or openssl failed (its message is kept)."""


@dataclass(frozen=True)
class HostCerts:
    """What one host's processes need for mutual TLS."""

    ca: Path
    cert: Path
    key: Path


def default_folder() -> Path:
    return Path(platformdirs.user_data_dir("tabletalk")) / "certs"


def host_folder() -> Path:
    """``TABLETALK_CERTS``, else the default folder's ``local`` host (what `up` issues)."""
    named = os.environ.get(CERTS_ENV)
    return Path(named) if named else default_folder() / "local"


def load_host(folder: Path) -> HostCerts:
    found = HostCerts(folder / CA_CERT, folder / HOST_CERT, folder / HOST_KEY)
    missing = [p.name for p in (found.ca, found.cert, found.key) if not p.is_file()]
    if missing:
        raise CertsError(
            f"a tls/ endpoint needs {', '.join(missing)} in {folder} (make them with "
            "`tabletalk certs init` and `tabletalk certs issue NAME --host HOST --out FOLDER`, "
            f"and point {CERTS_ENV} at that folder)"
        )
    return found


def init(folder: Path) -> bool:
    """The deployment's CA in ``folder``; False when it already has one (kept)."""
    if (folder / CA_CERT).is_file() and (folder / CA_KEY).is_file():
        return False
    _private(folder)
    _openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", f"ec_paramgen_curve:{CURVE}",
             "-nodes", "-keyout", str(folder / CA_KEY), "-out", str(folder / CA_CERT),
             "-days", str(DAYS), "-subj", "/CN=tabletalk deployment CA")  # fmt: skip
    (folder / CA_KEY).chmod(0o600)
    return True


def issue(ca_folder: Path, name: str, hosts: list[str], out: Path) -> HostCerts:
    """A certificate for host ``name`` valid for ``hosts`` (names or IP addresses), signed
    by the CA in ``ca_folder``, written with the CA's certificate to ``out``."""
    if not hosts:
        raise CertsError("issue needs at least one --host (a name or an IP address)")
    if not (ca_folder / CA_KEY).is_file():
        raise CertsError(f"no CA in {ca_folder}: run `tabletalk certs init` first")
    _private(out)
    names = ",".join(f"IP:{h}" if _is_ip(h) else f"DNS:{h}" for h in dict.fromkeys(hosts))
    with tempfile.TemporaryDirectory() as scratch:
        csr, ext = Path(scratch) / "host.csr", Path(scratch) / "host.ext"
        ext.write_text(f"subjectAltName={names}\nextendedKeyUsage=serverAuth,clientAuth\n")
        key_args = ["-newkey", "ec", "-pkeyopt", f"ec_paramgen_curve:{CURVE}", "-nodes"]
        _openssl("req", *key_args, "-keyout", str(out / HOST_KEY), "-out", str(csr),
                 "-subj", f"/CN={name}")  # fmt: skip
        _openssl("x509", "-req", "-in", str(csr), "-CA", str(ca_folder / CA_CERT), "-CAkey",
                 str(ca_folder / CA_KEY), "-CAcreateserial", "-out", str(out / HOST_CERT),
                 "-days", str(DAYS), "-extfile", str(ext))  # fmt: skip
    (out / HOST_KEY).chmod(0o600)
    shutil.copyfile(ca_folder / CA_CERT, out / CA_CERT)
    return load_host(out)


def ensure_local(folder: Path | None = None, router: str | None = None) -> HostCerts:
    """A CA and this machine's certificate, made once: what `up` uses when its router
    endpoint is tls/ and no TABLETALK_CERTS names other certificates. It is valid for
    loopback, and for the ``router`` endpoint's host where that is reachable from other
    hosts (a wildcard address adds this machine's name)."""
    ca = folder or default_folder()
    reached: list[str] = []  # the names other hosts reach this router by
    if router is not None and beyond_loopback(router):
        host = endpoint_host(router)
        reached = [host, socket.gethostname()] if _is_unspecified(host) else [host]
    local = ca / (f"local-{_safe_name(reached[0])}" if reached else "local")
    if not (local / HOST_CERT).is_file():
        init(ca)
        issue(ca, "localhost", ["localhost", "127.0.0.1", *reached], local)
    return load_host(local)


def endpoint_host(endpoint: str) -> str:
    """The host part of a Zenoh endpoint ("tcp/10.0.0.2:7447" -> "10.0.0.2"; IPv6
    brackets dropped); "" for a unix socket."""
    proto, _, address = endpoint.partition("/")
    if proto == "unixsock-stream":
        return ""
    return address.rpartition(":")[0].strip("[]")


def beyond_loopback(endpoint: str) -> bool:
    """Whether other hosts may reach ``endpoint``: a host name, a LAN address or a
    wildcard (0.0.0.0, ::) rather than loopback or a unix socket."""
    host = endpoint_host(endpoint)
    if not host or host.lower() in LOOPBACK_NAMES:
        return False
    try:
        return not ipaddress.ip_address(host).is_loopback
    except ValueError:
        return True  # a host name: other machines resolve it too


def secured(endpoint: str) -> str:
    """Mutual TLS by default across hosts: a tcp/ endpoint other hosts may reach becomes
    tls/ at the same address; anything else is kept as it is."""
    proto, _, address = endpoint.partition("/")
    return f"tls/{address}" if proto == "tcp" and beyond_loopback(endpoint) else endpoint


def _is_unspecified(host: str) -> bool:
    return _is_ip(host) and ipaddress.ip_address(host).is_unspecified


def _safe_name(host: str) -> str:
    return "".join(c if c.isalnum() or c in ".-" else "_" for c in host)


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _private(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    folder.chmod(0o700)


def _openssl(*args: str) -> None:
    if shutil.which("openssl") is None:
        raise CertsError("the openssl command is needed to make certificates (apt install openssl)")
    done = subprocess.run(["openssl", *args], capture_output=True, text=True, timeout=60)
    if done.returncode != 0:
        raise CertsError(f"openssl {args[0]} failed: {done.stderr.strip()[-400:]}")
