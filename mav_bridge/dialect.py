"""The AVVMS MAVLink dialect: generated once from `dialects/avvms.xml` with pymavlink's mavgen.

The generated module is cached per XML content hash in `$AVVMS_CACHE_DIR` (default
`~/.cache/avvms/dialects`), written to a temporary name and renamed, so concurrent processes are safe.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import os
import shutil
import tempfile
from functools import cache
from importlib import resources
from pathlib import Path
from types import ModuleType

import pymavlink
from pymavlink import mavutil

DIALECT_NAME = "avvms"


def dialect_xml() -> str:
    """Text of the dialect XML (for MAVSDK's MavlinkDirect.load_custom_xml and others)."""
    return resources.files("mav_bridge.dialects").joinpath("avvms.xml").read_text()


def _cache_dir() -> Path:
    base = os.environ.get("AVVMS_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "avvms", "dialects")
    return Path(base)


def _generate(target: Path) -> None:
    from pymavlink.generator import mavgen

    defs = Path(pymavlink.__file__).parent / "dialects" / "v20"
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("common.xml", "standard.xml", "minimal.xml", "development.xml"):
            shutil.copy(defs / name, tmp)
        xml = Path(tmp) / "avvms.xml"
        xml.write_text(dialect_xml())
        out = Path(tmp) / "avvms_gen.py"
        opts = mavgen.Opts(str(out), wire_protocol="2.0",
                           language="Python3", validate=False)
        with contextlib.redirect_stdout(io.StringIO()):  # mavgen prints its progress
            ok = mavgen.mavgen(opts, [str(xml)])
        if not ok:
            raise RuntimeError("mavgen failed to generate the avvms dialect")
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_target = tempfile.mkstemp(dir=target.parent, suffix=".py.tmp")
        os.close(fd)
        shutil.copy(out, tmp_target)
        os.replace(tmp_target, target)


@cache
def load() -> ModuleType:
    """The generated pymavlink module of the dialect (common.xml + AVVMS messages)."""
    digest = hashlib.sha256(dialect_xml().encode()).hexdigest()[:16]
    target = _cache_dir() / f"avvms_{digest}.py"
    if not target.exists():
        _generate(target)
    spec = importlib.util.spec_from_file_location(f"avvms_dialect_{digest}", target)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def use_in_mavutil() -> ModuleType:
    """Make pymavlink's mavutil connections encode and decode the AVVMS dialect; returns the module."""
    module = load()
    mavutil.mavlink = module
    mavutil.current_dialect = DIALECT_NAME
    return module
