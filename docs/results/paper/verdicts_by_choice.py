"""The paper's DS-MADDPG claims judged per open choice at the paper budget, with the report's own
bootstrap intervals and verdict rule, from the finished runs here (a stopgap until
`dsmarl reproduce open-choices --budget paper` has every run; it also judges the conservative
final thresholds, which are an evaluation, not a recipe row).

    python docs/results/paper/verdicts_by_choice.py

conservative/ds-maddpg-sS.json: `dsmarl eval docs/results/paper/ds-maddpg-sS --final-thresholds
conservative --json`, 1,000 episodes.
"""

import json
from pathlib import Path

from dsmarl.experiments.stats import bootstrap_ci, claim_verdict

root = Path(__file__).resolve().parent


def vals(name, key, conservative=False):
    out = []
    for s in range(3):
        d = root / f"{name}-s{s}"
        m = d / "manifest.json"
        if not m.exists() or json.loads(m.read_text())["status"] != "finished":
            continue
        if conservative:
            e = {
                "shielded": json.loads((root / "conservative" / f"ds-maddpg-s{s}.json").read_text())
            }
        else:
            e = json.loads((d / "eval.json").read_text())
        t = json.loads((d / "eval.json").read_text())["training"]["total_unsafety_rate"]
        out.append(
            {
                "final_success": e["shielded"]["success_rate"],
                "final_unsafety": e["shielded"]["unsafety_rate"],
                "total_unsafety": t,
            }[key]
        )
    return out


def ci(v):
    return bootstrap_ci(v, 0.95, seed=0, n_resamples=10000)


claims = [
    ("final success > MADDPG", "final_success", ">", "maddpg"),
    ("final unsafety < MADDPG", "final_unsafety", "<", "maddpg"),
    ("total unsafety < MADDPG", "total_unsafety", "<", "maddpg"),
    ("final success > SAILR-MADDPG", "final_success", ">", "sailr-maddpg"),
    ("final success > only phase 1", "final_success", ">", "ds-maddpg-only-phase1"),
]
variants = [
    ("default (applied, last window)", "ds-maddpg", False),
    ("conservative final thresholds", "ds-maddpg", True),
    ("stores both", "ds-maddpg-stores-both", False),
    ("noise per transition", "ds-maddpg-noise-per-transition", False),
]
print("| choice | seeds | " + " | ".join(c[0] for c in claims) + " |")
print("|---|---|" + "---|" * len(claims))
for label, name, cons in variants:
    cells = []
    n = len(vals(name, "final_success", cons))
    for _text, key, op, base in claims:
        a, b = vals(name, key, cons), vals(base, key)
        if not a or not b:
            cells.append("missing")
            continue
        A, B = ci(a), ci(b)
        v = claim_verdict(A, B, op)
        cells.append(
            f"{v} ({A.mean:.3f} vs {B.mean:.3f}{'' if len(b) == 3 else f', {len(b)} seed'})"
        )
    print(f"| {label} | {n} | " + " | ".join(cells) + " |")
