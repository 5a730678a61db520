#!/usr/bin/env python3
"""Markdown tables of `ego3dpose eval --json` results side by side (docs/results.md).

    scripts/results_table.py NAME=runs/benchmark/full/test.json NAME=... [--joints]

Prints the overall MPJPE / PA-MPJPE per run, then per motion category (the paper's Table 1
layout), and with --joints per joint.
"""
import json
import sys

# UnrealEgo's category ids that our synthetic motion uses (src/sim/retarget.cpp, procedural.cpp).
CATEGORY_NAMES = {
    "000": "uncategorised", "001": "jumping", "002": "falling", "003": "exercising",
    "004": "pulling", "005": "singing", "006": "rolling", "007": "crawling", "008": "lying",
    "009": "sitting", "010": "crouching", "012": "getting up", "016": "climbing / swinging",
    "017": "arm motions (reach, wave)", "018": "turning", "019": "squatting",
    "020": "walking / running", "021": "walking backwards", "022": "side steps",
    "023": "dancing", "024": "boxing", "025": "wrestling", "026": "soccer",
}


def main(argv):
    joints = "--joints" in argv
    runs = []
    for arg in argv:
        if arg == "--joints":
            continue
        name, _, path = arg.partition("=")
        if not path:
            sys.exit(f"expected NAME=PATH, got '{arg}'")
        with open(path) as f:
            runs.append((name, json.load(f)))
    if not runs:
        sys.exit(__doc__)
    header = "| | frames | " + " | ".join(f"{n} MPJPE / PA-MPJPE (mm)" for n, _ in runs) + " |"
    rule = "|---|---:|" + "---:|" * len(runs)
    print(header)
    print(rule)
    first = runs[0][1]
    print("| **all** | {} | {} |".format(first["overall"]["frames"], " | ".join(
        "**{:.1f}** / {:.1f}".format(r["overall"]["mpjpe_mm"], r["overall"]["pa_mpjpe_mm"])
        for _, r in runs)))
    for cat in sorted(first["categories"]):
        cells = []
        for _, r in runs:
            c = r["categories"].get(cat)
            cells.append("{:.1f} / {:.1f}".format(c["mpjpe_mm"], c["pa_mpjpe_mm"]) if c else "–")
        label = f"{cat} {CATEGORY_NAMES.get(cat, '')}".strip()
        print("| {} | {} | {} |".format(label, first["categories"][cat]["frames"], " | ".join(cells)))
    if joints:
        print()
        print("| joint | " + " | ".join(f"{n} MPJPE / PA-MPJPE (mm)" for n, _ in runs) + " |")
        print("|---|" + "---:|" * len(runs))
        for joint in first["overall"]["per_joint_mm"]:
            print("| {} | {} |".format(joint, " | ".join(
                "{:.1f} / {:.1f}".format(r["overall"]["per_joint_mm"][joint],
                                         r["overall"]["per_joint_pa_mm"][joint]) for _, r in runs)))


if __name__ == "__main__":
    main(sys.argv[1:])
