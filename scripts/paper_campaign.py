#!/usr/bin/env python3
"""Writes the campaign study files of the paper tables (issue 7).

Each table of studies/paper/ is its own study file, and the cache is keyed by the
physics of each point, so a point shared by several tables (the base case is in nearly
all of them) is simulated once. Run table by table, though, every table ends with a tail
of a few slow points while the GPU idles. A campaign file is the union of the points of
several tables as one explicit sweep: one long queue of evaluations keeps the GPU full
(--concurrent), fills the cache, and afterwards each table's own sweep finds every point
cached and only writes its report.

    python3 scripts/paper_campaign.py        # writes studies/paper/campaign_*.json

The values are copied from the table files as they are (no rounding), so a campaign
point and the table's point are the same scene and share one cache entry.
"""
import itertools
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
PAPER = os.path.join(HERE, "..", "studies", "paper")
BASE = os.path.join(HERE, "..", "studies", "base_case.json")

NAMED = {"L_b/L": "/baffles/length_ratio", "W_b/R": "/baffles/width_ratio", "N_b": "/baffles/count"}
STAGES = {
    "campaign_baffles": ["arrangements", "baffle_length", "baffle_width", "baffle_count"],
    "campaign_systems": ["fill", "speed", "diameter", "drum_size"],
}


def pointer_get(doc, pointer):
    for key in pointer.strip("/").split("/"):
        doc = doc[key]
    return doc


def table_points(study):
    """The table's points as {pointer: value}, in the table's order."""
    paths = [p.get("path") or NAMED[p["name"]] for p in study["parameters"]]
    explicit = study.get("sweep", {}).get("points")
    if explicit:
        rows = [p["values"] for p in explicit]
    else:
        rows = itertools.product(*[p["values"] for p in study["parameters"]])
    return [dict(zip(paths, row)) for row in rows]


def campaign(name, tables, base):
    studies = [json.load(open(os.path.join(PAPER, t + ".json"))) for t in tables]
    paths = []
    for s in studies:
        for p in s["parameters"]:
            path = p.get("path") or NAMED[p["name"]]
            if path not in paths:
                paths.append(path)
    points = []
    for s in studies:
        for point in table_points(s):
            full = [point.get(path, pointer_get(base, path)) for path in paths]
            if full not in points:
                points.append(full)
    first = studies[0]
    values = [sorted({p[k] for p in points}, key=lambda v: (isinstance(v, str), v))
              for k in range(len(paths))]
    return {
        "name": "paper_" + name,
        "base_scene": first["base_scene"],
        "fidelity": first["fidelity"],
        "objective": first["objective"],
        "backend": first["backend"],
        "replicates": first["replicates"],
        "base_seed": first["base_seed"],
        "parameters": [{"path": path, "values": v} for path, v in zip(paths, values)],
        "driver": "sweep",
        "sweep": {"points": [{"values": p} for p in points]},
    }


def main():
    base = json.load(open(BASE))
    for name, tables in STAGES.items():
        doc = campaign(name, tables, base)
        for t in tables:
            s = json.load(open(os.path.join(PAPER, t + ".json")))
            for key in ("base_scene", "fidelity", "objective", "replicates", "base_seed"):
                if s[key] != doc[key]:
                    raise SystemExit(f"{t}.json: {key} differs from the campaign's; one campaign needs one")
        out = os.path.join(PAPER, name + ".json")
        with open(out, "w") as f:
            json.dump(doc, f, indent=2)
            f.write("\n")
        print(f"{out}: {len(doc['sweep']['points'])} points x {doc['replicates']} seeds "
              f"(tables {', '.join(tables)})")


if __name__ == "__main__":
    main()
