"""The Zenoh key space of docs/interfaces.md §5: `[<namespace>/]avvms/<sysid>/<stream>`."""

from __future__ import annotations

from dataclasses import dataclass

ROOT = "avvms"
STREAMS = ("pose", "joints", "ee", "drives", "status", "statustext")
ALIVE = "alive"
MAVLINK = "mavlink"
_FORBIDDEN = set("*$#?")


def validate_namespace(namespace: str) -> str:
    """Return `namespace` if it is a valid key prefix ("" or chunks like `fleet/a`); raise ValueError."""
    if namespace == "":
        return namespace
    chunks = namespace.split("/")
    if any(not c or _FORBIDDEN & set(c) or c.startswith("@") for c in chunks):
        raise ValueError(f"namespace {namespace!r}: use chunks separated by '/', without '*$#?', leading '@', "
                         "empty chunks or leading/trailing '/'")
    return namespace


@dataclass(frozen=True)
class KeySpace:
    """Keys of one bridge: `base` is `avvms` or `<namespace>/avvms`."""

    namespace: str = ""

    def __post_init__(self) -> None:
        validate_namespace(self.namespace)

    @property
    def base(self) -> str:
        return f"{self.namespace}/{ROOT}" if self.namespace else ROOT

    def vehicle(self, sysid: int) -> str:
        return f"{self.base}/{sysid}"

    def stream(self, sysid: int, name: str) -> str:
        return f"{self.base}/{sysid}/{name}"

    def mavlink(self, sysid: int, msgname: str) -> str:
        return f"{self.base}/{sysid}/{MAVLINK}/{msgname}"

    def alive(self, sysid: int) -> str:
        return f"{self.base}/{sysid}/{ALIVE}"

    def everything(self) -> str:
        """Key expression of every key of every vehicle."""
        return f"{self.base}/**"

    def parse(self, key: str) -> tuple[int, str] | None:
        """(sysid, rest) of a key of this space (rest e.g. "pose" or "mavlink/HEARTBEAT"), else None."""
        prefix = self.base + "/"
        if not key.startswith(prefix):
            return None
        sysid_text, _, rest = key[len(prefix):].partition("/")
        if not sysid_text.isdigit() or not rest:
            return None
        return int(sysid_text), rest
