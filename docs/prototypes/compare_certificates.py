"""Compare two certificate.json files after removing the documented later changes (cdb23bf, 3ab6ff8, 8e83733) and timings; print what is left.

Usage: python docs/prototypes/compare_certificates.py BEFORE.json AFTER.json [N_SHOWN]
"""
import json, sys

def load(p):
    return json.load(open(p))

def norm(doc):
    doc = json.loads(json.dumps(doc))
    # cdb23bf: inputs.K, inputs.field_kind recorded; merged messages name the worst cell
    # 3ab6ff8: merged per-cell checks point to cells[i].checks / cells[i].handoff (no per_cell copy); max_boxes
    for c in doc.get("checks", []):
        ev = c.get("evidence", {})
        for k in ("per_cell", "n_cells", "stored_in", "worst_cell"):
            ev.pop(k, None)
        c.pop("message", None)
    doc.get("inputs", {}).pop("K", None)
    doc.get("inputs", {}).pop("field_kind", None)
    drop = {"seconds", "bb_seconds",  # CPU/wall timings: differ run to run by design
            "boxes", "max_boxes"}  # 3ab6ff8: box budgets recorded
    proof_drop = {"U_max", "V_max", "tol", "angle_slack", "arcs", "target_lines"}  # 8e83733

    def strip(x, key=None):
        if isinstance(x, dict):
            for k in list(x):
                if k in drop or (key == "proof" and k in proof_drop):
                    del x[k]
                else:
                    strip(x[k], k)
        elif isinstance(x, list):
            for v in x:
                strip(v, key)
    strip(doc)
    return doc

def walk(a, b, path, out):
    if type(a) != type(b):
        out.append((path, a, b)); return
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append((path + "/" + k, a.get(k, "<absent>") if k in a else "<absent>", b.get(k, "<absent>") if k in b else "<absent>"))
            else:
                walk(a[k], b[k], path + "/" + k, out)
    elif isinstance(a, list):
        if len(a) != len(b):
            out.append((path + "[len]", len(a), len(b)))
        for i, (x, y) in enumerate(zip(a, b)):
            walk(x, y, f"{path}[{i}]", out)
    elif a != b:
        out.append((path, a, b))

a, b = norm(load(sys.argv[1])), norm(load(sys.argv[2]))
out = []
walk(a, b, "", out)
print(len(out), "differences left after removing the documented later changes")
for p, x, y in out[:int(sys.argv[3]) if len(sys.argv) > 3 else 40]:
    sx, sy = json.dumps(x)[:150], json.dumps(y)[:150]
    print(p, "|", sx, "->", sy)
