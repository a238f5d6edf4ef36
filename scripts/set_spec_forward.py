"""Set forward-model parameters in every steady model of a table spec, in place.

Usage: ``python scripts/set_spec_forward.py SPEC.toml KEY=VALUE[,KEY=VALUE...]`` (for example
``tight_sets=2``). The values replace or add those keys in the spec's forward parameters, in every graded
level's and every per-horizon steady model's; the spec's comment header is kept. Used by
``scripts/fixed_wing_lofo.sh`` (``SPEC_FORWARD``) and ``scripts/insample_probe.sh``.
"""

from __future__ import annotations

import dataclasses
import sys

from premonitor.table.spec import TableSpec, write_spec_toml


def main(path: str, assignments: str) -> None:
    values = dict((key, float(value)) for key, value in (item.split("=") for item in assignments.split(",")))
    spec = TableSpec.from_toml(path)
    with open(path) as handle:
        header = "".join(line[2:] for line in handle if line.startswith("# "))

    def updated(forward):
        return tuple(sorted({**dict(forward), **values}.items()))

    write_spec_toml(dataclasses.replace(spec, forward=updated(spec.forward),
                                        level_forward=tuple(updated(f) for f in spec.level_forward),
                                        horizon_forward=tuple(updated(f) for f in spec.horizon_forward)),
                    path, header.rstrip())


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__.split("\n\n")[1])
    main(sys.argv[1], sys.argv[2])
