"""Where the services listen, and gRPC channels to them (plaintext on loopback, or mutual TLS)."""
from __future__ import annotations

import ipaddress
import json
import os
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

import grpc

PathLike = Union[str, "os.PathLike[str]"]

#: The services' port offsets from a base port, as ``ctree stack up --base-port`` lays them out.
PORT_OFFSETS = {"ingest": 0, "concept": 1, "policy": 2, "store": 3, "trainer": 4, "gateway": 5, "labeler": 6}

#: Channel options matching the services' own clients: 64 MiB messages, keepalive every 20 s.
CHANNEL_OPTIONS: List[Tuple[str, int]] = [
    ("grpc.max_send_message_length", 64 << 20),
    ("grpc.max_receive_message_length", 64 << 20),
    ("grpc.keepalive_time_ms", 20000),
    ("grpc.keepalive_timeout_ms", 10000),
]


@dataclass(frozen=True)
class StackAddresses:
    """The ``host:port`` of each service, and the certificates' directory ("" = plaintext).

    The defaults are the stack's default ports (50051-50057 on 127.0.0.1).
    """

    ingest: str = "127.0.0.1:50051"
    concept: str = "127.0.0.1:50052"
    policy: str = "127.0.0.1:50053"
    store: str = "127.0.0.1:50054"
    trainer: str = "127.0.0.1:50055"
    gateway: str = "127.0.0.1:50056"
    labeler: str = "127.0.0.1:50057"
    tls_dir: str = ""

    @classmethod
    def from_base_port(cls, base_port: int, host: str = "127.0.0.1", tls_dir: str = "") -> "StackAddresses":
        """The addresses ``ctree stack up --host HOST --base-port N`` gives the services."""
        return cls(**{name: f"{host}:{base_port + off}" for name, off in PORT_OFFSETS.items()}, tls_dir=tls_dir)

    @classmethod
    def from_stack_dir(cls, data_dir: PathLike) -> "StackAddresses":
        """The addresses ``ctree stack up --data DIR`` saved in ``DIR/stack.json``.

        Raises FileNotFoundError when there is no stack.json, ValueError when it is not a JSON
        object of strings.
        """
        path = Path(data_dir) / "stack.json"
        try:
            saved = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not JSON: {e}") from None
        if not isinstance(saved, dict):
            raise ValueError(f"{path}: not a JSON object")
        known = {f.name for f in fields(cls)}
        values: Dict[str, str] = {}
        for key, value in saved.items():
            if key in known:
                if not isinstance(value, str):
                    raise ValueError(f"{path}: '{key}' is not a string")
                values[key] = value
        return cls(**values)

    def with_overrides(self, **addresses: Optional[str]) -> "StackAddresses":
        """A copy with the given services' addresses replaced (None leaves one as it is)."""
        return replace(self, **{k: v for k, v in addresses.items() if v is not None})

    def of(self, service: str) -> str:
        """The address of ``service`` ("policy", "store", ...)."""
        if service not in PORT_OFFSETS:
            raise ValueError(f"unknown service '{service}' (one of {', '.join(PORT_OFFSETS)})")
        return getattr(self, service)


def is_loopback(address: str) -> bool:
    """Whether ``host:port`` names this machine (localhost, 127.0.0.0/8, ::1)."""
    host = address.rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class TlsFiles:
    """A client's mutual-TLS material from ``scripts/make_certs.sh DIR``: the CA, and the
    certificate and key of one identity (``operator``, ``viewer``, ...)."""

    root_certificates: bytes
    certificate_chain: bytes
    private_key: bytes

    @classmethod
    def load(cls, tls_dir: PathLike, identity: str = "operator") -> "TlsFiles":
        """Reads ``DIR/ca.pem``, ``DIR/<identity>.pem`` and ``DIR/<identity>.key``.

        Raises FileNotFoundError naming the missing file.
        """
        d = Path(tls_dir)
        parts = []
        for name in ("ca.pem", f"{identity}.pem", f"{identity}.key"):
            p = d / name
            if not p.is_file():
                raise FileNotFoundError(f"TLS: {p} is missing (certificates come from scripts/make_certs.sh DIR)")
            parts.append(p.read_bytes())
        return cls(*parts)


def make_channel(address: str, tls: Optional[TlsFiles]) -> grpc.Channel:
    """A channel to ``address``: mutual TLS with ``tls``, else plaintext (loopback only, as the
    services allow plaintext only there)."""
    if tls is None:
        if not is_loopback(address):
            raise ValueError(f"{address} is not loopback: a plaintext client reaches only a loopback "
                             "--insecure stack; give tls_dir (scripts/make_certs.sh DIR)")
        return grpc.insecure_channel(address, options=CHANNEL_OPTIONS)
    creds = grpc.ssl_channel_credentials(root_certificates=tls.root_certificates, private_key=tls.private_key,
                                         certificate_chain=tls.certificate_chain)
    return grpc.secure_channel(address, creds, options=CHANNEL_OPTIONS)
