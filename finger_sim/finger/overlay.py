"""Model edits without code: YAML overlay files and `--set dotted.key=value` edits.

An overlay is a partial finger parameter file merged over the base (mappings merge key
by key, anything else replaces), e.g. cut_pcl.yaml:
    ligaments: {pip: {pcl_dorsal: {ulnar: {enabled: false}, radial: {enabled: false}}}}
`--set ligaments.pip.pcl_dorsal.ulnar.enabled=false` does the same for one value; the
value is read as YAML (numbers, true/false, [lists], {mappings}). Edits apply in the
order given: overlays first, then --set. Typos are caught by the builder, which knows
every key.
"""
from __future__ import annotations

import copy

import yaml

from ..spec import SpecError, _Loader, read_yaml


def deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def parse_set(text: str) -> tuple[list, object]:
    """'a.b.c=value' -> (['a', 'b', 'c'], parsed value)."""
    if "=" not in text:
        raise SpecError([f"--set {text}: expected KEY.PATH=VALUE (e.g. ligaments.pip.pcl_dorsal.ulnar.enabled=false)"])
    key, val = text.split("=", 1)
    path = [p for p in key.strip().split(".")]
    if not key.strip() or any(not p for p in path):
        raise SpecError([f"--set {text}: empty key part in {key!r}; expected KEY.PATH=VALUE"])
    try:
        value = yaml.load(val, Loader=_Loader) if val.strip() else None
    except yaml.YAMLError as e:
        raise SpecError([f"--set {text}: value {val!r} is not valid YAML ({e})"])
    return path, value


def apply_set(params: dict, text: str) -> dict:
    path, value = parse_set(text)
    out = copy.deepcopy(params)
    node = out
    for i, p in enumerate(path[:-1]):
        nxt = node.get(p)
        if nxt is None:
            nxt = node[p] = {}
        elif not isinstance(nxt, dict):
            where = ".".join(path[:i + 1])
            raise SpecError([f"--set {text}: {where} is a {type(nxt).__name__} ({nxt!r}); expected a mapping"])
        node = nxt
    node[path[-1]] = value
    return out


def apply_edits(params: dict, overlays=(), sets=()) -> dict:
    out = params
    for f in overlays or ():
        data, _ = read_yaml(f, "an overlay YAML file (--overlay: a partial finger parameter file)")
        out = deep_merge(out, data)
    for s in sets or ():
        out = apply_set(out, s)
    return out
