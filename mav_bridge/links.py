"""MAVLink link URLs (`tcp://`, `tcpin://`, `udpin://`, `udpout://`) and per-instance port offsets."""

from __future__ import annotations

from dataclasses import dataclass

SCHEMES = ("tcp", "tcpin", "udpin", "udpout", "udp")

DEFAULT_HIL = "tcp://127.0.0.1:4560"
DEFAULT_GCS = "udpout://127.0.0.1:14550"
DEFAULT_API = "udpout://127.0.0.1:14540"
DEFAULT_BRIDGE_OUT = "udpout://127.0.0.1:14560"
DEFAULT_BRIDGE_IN = "udpin://127.0.0.1:14560"


@dataclass(frozen=True)
class LinkUrl:
    """A parsed link URL: scheme, host and port."""

    scheme: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}://{self.host}:{self.port}"

    def with_port_offset(self, offset: int) -> LinkUrl:
        return LinkUrl(self.scheme, self.host, self.port + offset)

    def mavutil_device(self) -> str:
        """The device string pymavlink's `mavutil.mavlink_connection` takes (`udpin:host:port`, ...)."""
        scheme = {"tcp": "tcp", "tcpin": "tcpin", "udpin": "udpin", "udpout": "udpout", "udp": "udpin"}[self.scheme]
        return f"{scheme}:{self.host}:{self.port}"


def parse_url(url: str) -> LinkUrl:
    """Parse `scheme://host:port`; raises ValueError naming what is wrong."""
    if "://" not in url:
        raise ValueError(f"link URL {url!r}: expected scheme://host:port with scheme in {SCHEMES}")
    scheme, rest = url.split("://", 1)
    if scheme not in SCHEMES:
        raise ValueError(f"link URL {url!r}: unknown scheme {scheme!r} (use one of {SCHEMES})")
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise ValueError(f"link URL {url!r}: missing host or port")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"link URL {url!r}: port {port_text!r} is not a number") from None
    if not 0 < port < 65536:
        raise ValueError(f"link URL {url!r}: port {port} out of range")
    return LinkUrl(scheme, host, port)


def instance_url(url: str, instance: int) -> LinkUrl:
    """The URL for fleet instance `instance` (every port offset by the instance number)."""
    return parse_url(url).with_port_offset(instance)
