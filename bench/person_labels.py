"""The person's label corrections, played by the simulator (issue 26's loop, outside CI).

A lab corrects the detector's labels in the COCO file `feeding dataset export` writes
before it fine-tunes: the person knows what the robot tried to pick. Here the simulator
knows: for every attempt record of the export directories, the try of a bench/plates.py
result it belongs to (same session, its trial logged within the try's wall-clock span),
and that try's first contact names the food. The annotation of the attempt's item in its
frame (coco.json, the box over the record's, IoU at least 0.5) gets that food as its
category; the other boxes stay as the detector drew them (nobody was asked about them).
The detector's file is kept beside it as ``coco.detector.json``; running again starts
from it. training/finetune.py and training/detector_finetune.py then read the corrected
labels.

    .venv/bin/python bench/person_labels.py --records out/loop/explore --results out/loop/explore*.json
"""

import argparse
import json
import shutil
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "training"))
from finetune import over_box  # noqa: E402
from plates import session_tag  # noqa: E402


def try_of(record: dict, tries: list) -> dict | None:
    """The try whose wall-clock span holds the record's trial (None: none or several)."""
    t = record.get("trial_log_time_ns", 0) / 1e9
    hits = [tr for tr in tries if tr["robot"].get("wall_span_s")
            and tr["robot"]["wall_span_s"][0] - 0.5 <= t <= tr["robot"]["wall_span_s"][1] + 3.0]
    return hits[0] if len(hits) == 1 else None


def correct(export: Path, run: dict) -> Counter:
    """Corrects ``export``'s coco.json from ``run``'s contacts; the counts of what happened."""
    n = Counter()
    original = export / "coco.detector.json"
    if not original.exists():
        shutil.copyfile(export / "coco.json", original)
    doc = json.loads(original.read_text())
    names = {int(c["id"]): c["name"] for c in doc["categories"]}
    ids = {v: k for k, v in names.items()}
    for line in (export / "attempts.jsonl").read_text().splitlines():
        if not line.strip():
            continue
        rec = json.loads(line)
        tr = try_of(rec, run["tries"])
        if tr is None or not tr["sim"]:
            n["no contact to name the food"] += 1
            continue
        food = tr["sim"][0]["food"]
        anns = [a for a in doc["annotations"] if a["image_id"] == rec.get("coco_image_id")]
        k = over_box([a["bbox"] for a in anns], rec["box"])
        if k is None:
            n["no annotation over the item"] += 1
            continue
        if food not in ids:
            ids[food] = max(ids.values(), default=0) + 1
            doc["categories"].append({"id": ids[food], "name": food})
        n["already right" if names.get(anns[k]["category_id"]) == food else "corrected"] += 1
        anns[k]["category_id"] = ids[food]
    (export / "coco.json").write_text(json.dumps(doc, indent=1))
    return n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--records", type=Path, required=True, help="the directory of the dataset_* exports")
    ap.add_argument("--results", type=Path, nargs="+", required=True, help="bench/plates.py result JSONs")
    a = ap.parse_args()
    total = Counter()
    for path in a.results:
        try:
            runs = json.loads(path.read_text())["runs"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            print(f"person_labels: {path}: not a bench/plates.py result ({e})", file=sys.stderr)
            return 2
        for run in runs:
            export = a.records / f"dataset_{session_tag(run['policy'], run['kind'], run['seed'])}"
            if not (export / "coco.json").is_file():
                total["sessions without an export"] += 1
                continue
            try:
                total += correct(export, run)
            except (OSError, ValueError, KeyError, TypeError) as e:
                print(f"person_labels: {export}: {e}", file=sys.stderr)
                return 2
    print("person_labels: " + ", ".join(f"{k} {v}" for k, v in sorted(total.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
