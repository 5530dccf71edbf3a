"""Plug-ins from installed packages: plants and effects come in through entry-point groups (like python-can's
interfaces). One reader for both registries."""

from __future__ import annotations

__all__ = ["load_entry_points"]


def load_entry_points(group: str, into: dict[str, tuple[str, str]]) -> None:
    """Add `name = "module:Class"` entries of an entry-point group to a registry (module, class), keeping the
    built-in entries of the same name."""
    try:
        from importlib.metadata import entry_points

        for ep in entry_points(group=group):
            mod, _, cls = ep.value.partition(":")
            into.setdefault(ep.name, (mod, cls))
    except Exception:  # noqa: BLE001 - a broken third-party entry point must not break the core
        pass
