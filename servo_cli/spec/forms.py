"""A spec's written forms: the resolved spec as TOML, and its hash."""

from __future__ import annotations

import hashlib
import json

from servo_cli.spec.schema import ExperimentSpec, resolved


def to_toml(spec: ExperimentSpec) -> str:
    """Return the resolved spec (``resolved``) as a TOML document."""
    import tomli_w

    return tomli_w.dumps(resolved(spec), multiline_strings=True)


def spec_hash(spec: ExperimentSpec) -> str:
    """Return the SHA-256 of the resolved spec's canonical JSON.

    The parameters enter as the paper's whole table with the spec's overrides applied, and the
    metric settings with their defaults, so an override that restates a default
    (``--set params.c=2.99``) leaves the hash as it is.
    """
    data = spec.model_dump(mode="json") | {
        "params": spec.param_values(),
        "metrics": spec.metric_values(),
    }
    canon = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canon.encode()).hexdigest()
