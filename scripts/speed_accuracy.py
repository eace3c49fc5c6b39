#!/usr/bin/env python3
"""Speed against accuracy (issue 5): the table and the charts of a speed/accuracy study.

    python3 scripts/speed_accuracy.py STUDY.json REPORT_DIR [--stability-map MAP_REPORT_DIR]

Reads REPORT_DIR/evaluations.csv and REPORT_DIR/curves.csv (written by `tumbler sweep` or
`tumbler report`) and writes into REPORT_DIR:
  speed_accuracy.csv   one row per setting (the seeds of a setting pooled)
  speed_accuracy.md    the same as a Markdown table
  speed_accuracy.png   accuracy against cost, each setting a point, the reference's
                       seed-to-seed noise drawn as a band
  stability_map.png    dt/dt_Hertz against Y: survived, caught by the stability number
                       (unresolved contact), caught by overlap / NaN / energy (blew up);
                       with --stability-map, the points of that study's report as well.

The reference is the study's first sweep point (by convention; studies/speed_accuracy*.json
put dt = 1e-6 s, Y = 2e7 Pa, double there, with several seeds). Accuracy of a setting:
  - the RMS difference of its Lacey curves M(t) from the reference's mean curve over
    their common time range, averaged over its seeds;
  - |t90 - t90_ref| for the raw and the fitted mixing time (means over seeds).
The yardstick is the reference's own seed-to-seed spread: the RMS distance of each
reference seed from the mean of the other seeds, and the standard deviation of t90.
Cost: wall seconds per simulated second of the mixing phase (mean over seeds), as the runs
took it: on the GPU several points share the card (`--concurrent`), so the wall time of one
point depends on what ran beside it. Hence also the work speed-up, the reference's
particle-steps per simulated second (N / dt) over the setting's: what the speed-up would be
at a constant cost per particle-step (it leaves out that float steps are cheaper on the
GPU and that larger steps rebuild the neighbour list more often).
"""
import csv
import json
import math
import os
import statistics
import sys


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def mean(xs):
    xs = [x for x in xs if math.isfinite(x)]
    return statistics.fmean(xs) if xs else math.nan


def stdev(xs):
    xs = [x for x in xs if math.isfinite(x)]
    return statistics.stdev(xs) if len(xs) > 1 else math.nan


def curve_of(curves, index):
    return {round(number(r["time_s"]), 9): number(r["lacey"]) for r in curves if int(r["index"]) == index}


def mean_curve(cs):
    common = set.intersection(*[set(c) for c in cs]) if cs else set()
    return {t: statistics.fmean(c[t] for c in cs) for t in common}


def rms_distance(c, ref):
    common = sorted(set(c) & set(ref))
    if not common:
        return math.nan
    return math.sqrt(statistics.fmean((c[t] - ref[t]) ** 2 for t in common))


def fmt(x, digits=3):
    if not math.isfinite(x):
        return ""
    return f"{x:.{digits}g}"


def label(setting, ref):
    names = {"/time/dt": "dt", "/particles/youngs_modulus": "Y", "/numerics/force_precision": "",
             "/drum/radius": "R", "/drum/length": None}
    parts = []
    for (k, v), (_, rv) in zip(setting, ref):
        if v == rv or names.get(k, k) is None:
            continue
        name = names.get(k, k)
        shown = v if math.isnan(number(v)) else f"{number(v):g}"
        parts.append(shown if name == "" else f"{name}={shown}")
    return " ".join(parts) if parts else "reference"


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    study = json.load(open(argv[1]))
    out = argv[2]
    maps = [out]
    if "--stability-map" in argv:
        maps.append(argv[argv.index("--stability-map") + 1])
    rows = read_csv(os.path.join(out, "evaluations.csv"))
    curves = read_csv(os.path.join(out, "curves.csv"))
    params = [p["path"] if "path" in p else p["name"] for p in study["parameters"]]
    first = study["sweep"]["points"][0]
    first = first["values"] if isinstance(first, dict) else first

    def key(r):
        return tuple((p, r[p]) for p in params)

    ref_key = tuple((p, str(v) if isinstance(v, str) else None) for p, v in zip(params, first))
    groups = {}
    for i, r in enumerate(rows):
        if r["status"] == "not_evaluated":
            continue
        r["_index"] = int(r["index"])
        groups.setdefault(key(r), []).append(r)
    # The reference group: the one whose values equal the first sweep point's.
    def matches(k):
        for (p, v), want in zip(k, first):
            if isinstance(want, str):
                if v != want:
                    return False
            elif not math.isclose(number(v), want, rel_tol=1e-9):
                return False
        return True
    ref_keys = [k for k in groups if matches(k)]
    if not ref_keys:
        print("speed_accuracy: the reference point has no evaluations yet", file=sys.stderr)
        return 1
    ref_key = ref_keys[0]
    ref_rows = [r for r in groups[ref_key] if r["status"] in ("ok", "censored")]
    ref_curves = [curve_of(curves, r["_index"]) for r in ref_rows]
    ref_mean = mean_curve(ref_curves)
    loo = []
    for i, c in enumerate(ref_curves):
        others = [o for j, o in enumerate(ref_curves) if j != i]
        if others:
            loo.append(rms_distance(c, mean_curve(others)))
    noise_rms = mean(loo)
    noise_rms_max = max(loo) if loo else math.nan
    ref_t90_fit = mean([number(r["t90_fit_s"]) for r in ref_rows])
    ref_t90_raw = mean([number(r["t90_raw_s"]) for r in ref_rows])
    spread_fit = stdev([number(r["t90_fit_s"]) for r in ref_rows])
    spread_raw = stdev([number(r["t90_raw_s"]) for r in ref_rows])
    ref_cost = mean([number(r["mixing_wall_s"]) / number(r["mixing_simulated_s"]) for r in ref_rows])
    def work(r):  # particle-steps per simulated second (NaN for a run that recorded none)
        n, dt = number(r["particle_count"]), number(r["dt_s"])
        return n / dt if n > 0 and dt > 0 else math.nan
    ref_work = work(ref_rows[0])

    table = []
    for k, rs in groups.items():
        good = [r for r in rs if r["status"] in ("ok", "censored")]
        bad = [r for r in rs if r["status"] not in ("ok", "censored")]
        cost = mean([number(r["mixing_wall_s"]) / number(r["mixing_simulated_s"]) for r in good])
        t90f = mean([number(r["t90_fit_s"]) for r in good])
        t90r = mean([number(r["t90_raw_s"]) for r in good])
        if k == ref_key:
            dist = noise_rms  # the reference against itself: its leave-one-out spread
        else:
            dist = mean([rms_distance(curve_of(curves, r["_index"]), ref_mean) for r in good])
        causes = sorted({r["instability_cause"] for r in bad if r["instability_cause"]})
        table.append({
            "setting": label(k, ref_key),
            "dt_s": number(rs[0]["dt_s"]),
            "dt_over_dt_hertz": number(rs[0]["dt_over_dt_hertz"]),
            "youngs_modulus_pa": number(rs[0]["youngs_modulus_pa"]),
            "force_precision": dict(k).get("/numerics/force_precision", "double"),
            "particle_count": int(number(rs[0]["particle_count"])),
            "seeds": len(rs),
            "unstable_seeds": len(bad),
            "instability_cause": "/".join(causes),
            "wall_per_simulated_s": cost,
            "speed_up": ref_cost / cost if math.isfinite(cost) else math.nan,
            "work_speed_up": ref_work / work(rs[0]) if work(rs[0]) > 0 else math.nan,
            "t90_raw_s": t90r,
            "t90_fit_s": t90f,
            "abs_dt90_raw_s": abs(t90r - ref_t90_raw),
            "abs_dt90_fit_s": abs(t90f - ref_t90_fit),
            "rms_dM": dist,
            "within_noise": (dist <= noise_rms_max and abs(t90f - ref_t90_fit) <= 2 * spread_fit)
            if good and not bad and math.isfinite(dist) else False,
            "_ref": k == ref_key,
        })
    table.sort(key=lambda t: (not t["_ref"], -t["wall_per_simulated_s"] if math.isfinite(t["wall_per_simulated_s"]) else 0))

    cols = [c for c in table[0] if not c.startswith("_")]
    with open(os.path.join(out, "speed_accuracy.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for t in table:
            w.writerow(["" if isinstance(t[c], float) and not math.isfinite(t[c]) else t[c] for c in cols])
    with open(os.path.join(out, "speed_accuracy.md"), "w") as f:
        f.write(f"Reference: {ref_key and label(ref_key, ref_key)} = "
                + ", ".join(f"{p} {v}" for p, v in ref_key)
                + f"; {len(ref_rows)} seeds. Noise (reference seed to seed): RMS dM {fmt(noise_rms)} "
                f"(largest {fmt(noise_rms_max)}), t90_fit {fmt(ref_t90_fit)} +- {fmt(spread_fit)} s, "
                f"t90_raw {fmt(ref_t90_raw)} +- {fmt(spread_raw)} s.\n\n")
        f.write("| setting | dt [s] | dt/dt_H | Y [Pa] | precision | N | seeds (unstable) | "
                "wall s per sim s | speed-up | work speed-up | t90 raw [s] | t90 fit [s] | abs dt90 fit [s] | "
                "RMS dM | within noise |\n")
        f.write("|" + "---|" * 15 + "\n")
        for t in table:
            unstable = f"{t['seeds']} ({t['unstable_seeds']}{': ' + t['instability_cause'] if t['instability_cause'] else ''})"
            f.write(f"| {t['setting']} | {fmt(t['dt_s'])} | {fmt(t['dt_over_dt_hertz'], 2)} | "
                    f"{fmt(t['youngs_modulus_pa'])} | {t['force_precision']} | {t['particle_count']} | "
                    f"{unstable} | {fmt(t['wall_per_simulated_s'])} | {fmt(t['speed_up'])} | {fmt(t['work_speed_up'])} | "
                    f"{fmt(t['t90_raw_s'])} | {fmt(t['t90_fit_s'])} | {fmt(t['abs_dt90_fit_s'], 2)} | "
                    f"{fmt(t['rms_dM'], 2)} | {'yes' if t['within_noise'] else 'no'} |\n")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("speed_accuracy: python3-matplotlib is missing; tables written, no charts", file=sys.stderr)
        return 0

    # What the wall times were measured on (the evaluations record the backend and device).
    backends = sorted({r["backend"] for r in rows if r.get("backend")})
    devices = sorted({r["device"] for r in rows if r.get("backend") == "cuda" and r.get("device")})
    if backends == ["cuda"]:
        cost_label = ("wall seconds per simulated second (mixing; CUDA, " + ", ".join(devices)
                      + ", points sharing the card)")
    else:
        cost_label = "wall seconds per simulated second (mixing; " + "/".join(backends) + " backend)"
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2))
    for ax, metric, band, ylabel in (
            (axes[0], "rms_dM", noise_rms_max, "RMS difference of M(t) from the reference"),
            (axes[1], "abs_dt90_fit_s", 2 * spread_fit, "|t90_fit - t90_fit,ref| [s]")):
        ax.axhspan(0, band, color="0.85", label="reference seed-to-seed noise")
        top = max([t[metric] for t in table if math.isfinite(t[metric])] + [band]) * 1.15
        for t in table:
            x = t["wall_per_simulated_s"]
            if t["unstable_seeds"] == t["seeds"]:
                continue
            y = t[metric]
            mk = "*" if t["_ref"] else ("s" if t["force_precision"] == "float" else "o")
            ax.plot([x], [y], mk, ms=10 if t["_ref"] else 7,
                    color="C3" if t["unstable_seeds"] else "C0")
            ax.annotate(t["setting"] + (f" ({t['unstable_seeds']}/{t['seeds']} unstable)" if t["unstable_seeds"] else ""),
                        (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set_xscale("log")
        ax.set_ylim(0, top)
        ax.set_xlabel(cost_label)
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper right", fontsize=8)
    unstable = [t["setting"] for t in table if t["unstable_seeds"] == t["seeds"]]
    fig.suptitle(f"{study.get('name', '')}: accuracy against cost"
                 + (f"  (unstable, not drawn: {', '.join(unstable)})" if unstable else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "speed_accuracy.png"), dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 5))
    styles = {"survived": ("o", "C2"), "unresolved": ("^", "C1"), "blew up": ("x", "C3")}
    seen = set()
    for d in maps:
        for r in read_csv(os.path.join(d, "evaluations.csv")):
            if r["status"] == "not_evaluated":
                continue
            cause = r["instability_cause"]
            kind = "survived" if r["status"] in ("ok", "censored") else (
                "unresolved" if cause == "stiffness" else "blew up")
            mk, c = styles[kind]
            ax.plot([number(r["dt_over_dt_hertz"])], [number(r["youngs_modulus_pa"])], mk, color=c,
                    ms=8, mfc="none" if d != out else c,
                    label=kind if kind not in seen else None)
            seen.add(kind)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.axvline(1.0, color="0.5", ls="--", lw=0.8)
    ax.set_xlabel("dt / dt_Hertz")
    ax.set_ylabel("Young's modulus Y [Pa]")
    ax.set_title("stability map: survived / caught by the stability number (unresolved contact) /\n"
                 "blew up (overlap > 5 % d, NaN, energy); filled: " + study.get("name", "this study")
                 + (", open: " + ", ".join(os.path.basename(os.path.normpath(m)) for m in maps[1:])
                    if len(maps) > 1 else ""), fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "stability_map.png"), dpi=120)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
