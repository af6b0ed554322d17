"""Reading an app's composed config: the required values, plain containers, optional strings and lists."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from omegaconf import DictConfig, OmegaConf

from suittrack.errors import SuitTrackError

__all__ = ["as_list", "optional_str", "plain_config", "require_values"]


def require_values(cfg: DictConfig) -> None:
    """Raises :class:`SuitTrackError` naming the first key left ``???`` (``data: a value is required (data=...)``)."""
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")


def plain_config(cfg: DictConfig | Mapping[str, Any]) -> dict[str, Any]:
    """``cfg`` resolved into plain dicts and lists, once :func:`require_values` holds."""
    doc = cfg if OmegaConf.is_config(cfg) else OmegaConf.create(dict(cfg))
    assert isinstance(doc, DictConfig)
    require_values(doc)
    plain = OmegaConf.to_container(doc, resolve=True)
    assert isinstance(plain, dict)
    return {str(k): v for k, v in plain.items()}


def optional_str(value: object) -> str | None:
    """A config value as a string, ``None`` as is."""
    return None if value is None else str(value)


def as_list(node: object) -> list[Any]:
    """A config list node as a plain list."""
    items = OmegaConf.to_container(node) if OmegaConf.is_config(node) else node
    assert isinstance(items, list)
    return items
