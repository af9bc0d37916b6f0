"""Virtual experiments of PROTOCOLS.md: `finger-sim run params/finger.yaml --protocol NAME`."""
from __future__ import annotations

from ..spec import SpecError


def _registry():
    from . import analyses, estimate, experiments, flexion, joint_moments, rest
    return {**analyses.PROTOCOLS, "flexion": flexion.protocol, "rest": rest.protocol, "estimate-ligaments": estimate.protocol,
            "force-hold": experiments.force_hold, "pcl-dorsal-cut": experiments.pcl_dorsal_cut,
            "orl-sweep": experiments.orl_sweep, "acl-length": experiments.acl_length,
            "joint-moments": joint_moments.protocol}


def run_protocol(args) -> int:
    from .common import Context
    reg = _registry()
    name = args.protocol or "flexion"
    if name not in reg:
        raise SpecError([f"--protocol {name}: unknown protocol; expected one of {sorted(reg)}"])
    ctx = Context(args.scene, args.out, args.overlay, args.set, args.from_dir, args.quiet, args.t_end)
    return reg[name](ctx)
