"""``anytimefusion inspect``: Table I figures of a recording and, with ground truth, how hard
it is (see ``anytimefusion.sim.inspection`` for the definitions)."""

from __future__ import annotations

import argparse
import json

from anytimefusion.io.recording import open_recording, read_truth
from anytimefusion.sim.inspection import compare_with_paper, summarise

NAME = "inspect"
HELP = "print the Table I figures (and difficulty measures, with ground truth) of a recording"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", help="recording directory")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _fmt(v: object) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def run(args: argparse.Namespace) -> int:
    rec = open_recording(args.recording)
    summary = summarise(rec, read_truth(args.recording))
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    scenario = str(rec.manifest.get("extra", {}).get("scenario", ""))
    print(f"recording {args.recording}  ({rec.source})")
    rows = compare_with_paper(summary, scenario)
    if rows:
        print(f"\nTable I ({scenario})        paper   simulated   ratio")
        for name, p, s, ratio in rows:
            print(f"  {name:<24}{_fmt(p):>7}{_fmt(s):>12}{_fmt(ratio):>8}")
    else:
        print(f"\n  frames                {summary['frames']}")
        for cam, n in summary["camera_objects"].items():
            print(f"  camera_objects.{cam:<8}{n}")
        print(f"  radar_objects         {summary['radar_objects']}")
        print(f"  gt_pairs              {_fmt(summary['gt_pairs'])}")
        print(f"  actual_objects        {summary['actual_objects']}")
    if "difficulty" in summary:
        print("\ndifficulty")
        for k, v in summary["difficulty"].items():
            print(f"  {k:<42}{_fmt(v)}")
        for k, v in summary.get("notes", {}).items():
            print(f"  ({k:<40}{_fmt(v)})")
    else:
        print("\n(no ground truth: difficulty not measured)")
    return 0
