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

Tables 5-6 cost about three times one session's device time at 3 seeds, and their
large points (the 2 mm grains, the 75 and 100 mm drums: 3.4-8x the grains) each need
most of a 600-s device call (the 100 mm drum alone, 8x the grains, about 300 s as a pair). So campaign_systems is also written as two one-seed files,
campaign_systems_seed1_large.json (the 100 mm drum) and campaign_systems_seed1_small.json
(the rest), each ordered by estimated cost, largest first so the long runs start first
(estimate: grains x steps, grains ~ fill R^2 L / d^3, steps ~ 1/dt with dt the screening
step, the largest 1-2-5 value at or below 1.6 dt_Hertz, which is proportional to d: the
2 mm grains run at 1e-5 s against the base case's 2e-5 s, 6.75x the base case's cost). Seed 1 of a point is the same
cache entry as replicate 1 of the 3-seed campaign, which later finds it cached.
"""
import itertools
import json
import math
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


LARGE_COST = 7.0  # relative to the base case: points above it (the 100 mm drum, 8x) go to the _large file
SCREENING_DT_OVER_HERTZ = 1.6  # study/fidelity_levels.cpp, "screening"


def hertz_dt(diameter, base):
    """SPEC 4's Hertz criterion for a grain of this diameter and the base case's material."""
    p = base["particles"]
    r = 0.5 * diameter
    m = p["density"] * 4.0 / 3.0 * math.pi * r ** 3
    k = (2.0 / 3.0) * p["youngs_modulus"] / (1.0 - p["poisson_ratio"] ** 2) * 0.1 * r
    return 0.1 * math.sqrt(m / k)


def screening_dt(diameter, base):
    """The largest 1-2-5 step at or below the screening multiple of dt_Hertz."""
    target = SCREENING_DT_OVER_HERTZ * hertz_dt(diameter, base)
    k = math.floor(math.log10(target))
    return max(m * 10.0 ** k for m in (1.0, 2.0, 5.0) if m * 10.0 ** k <= target * (1 + 1e-12))


def relative_cost(doc, point, base):
    """grains x steps of a campaign point relative to the base case (see the docstring)."""
    v = dict(zip([p["path"] for p in doc["parameters"]], point))
    get = lambda path: v.get(path, pointer_get(base, path))
    ratio = lambda path: get(path) / pointer_get(base, path)
    grains = ratio("/particles/fill") * ratio("/drum/radius") ** 2 * ratio("/drum/length") \
        / ratio("/particles/diameter") ** 3
    d0 = pointer_get(base, "/particles/diameter")
    return grains * screening_dt(d0, base) / screening_dt(get("/particles/diameter"), base)


def one_seed_splits(doc, base):
    """The campaign as two one-seed files (large and small points), costliest first."""
    costed = sorted(((relative_cost(doc, p["values"], base), p) for p in doc["sweep"]["points"]),
                    key=lambda cp: -cp[0])
    out = {}
    for part, keep in (("large", lambda c: c > LARGE_COST), ("small", lambda c: c <= LARGE_COST)):
        d = dict(doc)
        d["name"] = doc["name"] + "_seed1_" + part
        d["replicates"] = 1
        d["sweep"] = {"points": [p for c, p in costed if keep(c)]}
        out[part] = d
    return out


def write(path, doc):
    with open(path, "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    print(f"{path}: {len(doc['sweep']['points'])} points x {doc['replicates']} seeds")


def main():
    base = json.load(open(BASE))
    for name, tables in STAGES.items():
        doc = campaign(name, tables, base)
        for t in tables:
            s = json.load(open(os.path.join(PAPER, t + ".json")))
            for key in ("base_scene", "fidelity", "objective", "replicates", "base_seed"):
                if s[key] != doc[key]:
                    raise SystemExit(f"{t}.json: {key} differs from the campaign's; one campaign needs one")
        write(os.path.join(PAPER, name + ".json"), doc)
        if name == "campaign_systems":
            for part, d in one_seed_splits(doc, base).items():
                write(os.path.join(PAPER, f"{name}_seed1_{part}.json"), d)


if __name__ == "__main__":
    main()
