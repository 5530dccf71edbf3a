"""MCAP files on disk, below any codec: the magic, finding the .mcap of a rosbag2 directory, opening it checked.

Shared by the bench-log codec (io/mcap_log.py) and the recovery tool (io/mcap_recover.py).
"""

from __future__ import annotations

import os

import yaml

from ..errors import CodecError

__all__ = ["MCAP_MAGIC", "find_mcap_file", "open_checked"]

MCAP_MAGIC = b"\x89MCAP0\r\n"


def find_mcap_file(path: str) -> str:
    """The .mcap inside a rosbag2 directory (metadata.yaml's relative_file_paths, else the only *.mcap)."""
    if not os.path.isdir(path):
        return path
    meta = os.path.join(path, "metadata.yaml")
    if os.path.isfile(meta):
        try:
            with open(meta, encoding="utf-8") as fh:
                info = (yaml.safe_load(fh) or {}).get("rosbag2_bagfile_information", {})
        except yaml.YAMLError as exc:
            raise CodecError(f"{meta}: not valid YAML ({str(exc).splitlines()[0]})") from None
        files = [f for f in info.get("relative_file_paths", []) if str(f).endswith(".mcap")]
        if info.get("storage_identifier") not in (None, "mcap"):
            raise CodecError(
                f"{meta}: storage_identifier is {info.get('storage_identifier')!r}, only 'mcap' is supported"
            )
        if len(files) > 1:
            raise CodecError(f"{meta}: split bags ({len(files)} files) are not supported as bench logs")
        if files:
            f = os.path.join(path, files[0])
            if not os.path.isfile(f):
                raise CodecError(f"{meta}: listed file {files[0]} is missing")
            return f
    found = sorted(f for f in os.listdir(path) if f.endswith(".mcap"))
    if len(found) != 1:
        raise CodecError(f"{path}: expected one .mcap file in the rosbag2 directory, found {len(found)}")
    return os.path.join(path, found[0])


def open_checked(path: str):
    """Open an MCAP for reading after checking both magics (a missing footer = truncated/killed recording)."""
    try:
        fh = open(path, "rb")
    except FileNotFoundError:
        raise CodecError(f"{path}: no such file") from None
    size = os.fstat(fh.fileno()).st_size
    head = fh.read(8)
    if head != MCAP_MAGIC:
        fh.close()
        raise CodecError(f"{path}: not an MCAP file (bad magic at byte 0)")
    fh.seek(max(0, size - 8))
    if size < 16 or fh.read(8) != MCAP_MAGIC:
        fh.close()
        raise CodecError(
            f"{path}: truncated MCAP (no footer at byte {size}); a killed recording can be "
            f"repaired with `clutch-sim recover {path}`"
        )
    fh.seek(0)
    return fh
