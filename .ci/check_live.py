#!/usr/bin/env python3
"""What a live stream delivered (`geomimic ... --connect URL`, received by the PyPI `rerun
--port P --save LIVE.rrd`) against the recording geomimic wrote to its file:

    check_live.py FILE.rrd LIVE.rrd

The live recording must hold the same entities as the file, each with the same number of
rows on each timeline (the trials arrive in the order they finish, so chunk boundaries and row
ids differ), and a blueprint must have arrived. Prints the numbers; exits 1 on the first
difference.
"""
import sys
import warnings
from collections import Counter

# A receiver's file has no footer (it is written as the stream arrives); the reader says so.
warnings.filterwarnings("ignore", message="RRD file has no footer")


def fail(msg):
    print(f"check_live: {msg}", file=sys.stderr)
    sys.exit(1)


def rows(path):
    """(entity, timeline or 'static') -> rows, over the recording store's chunks."""
    from rerun.experimental import RrdReader
    out = Counter()
    for c in RrdReader(str(path)).stream().to_chunks():
        e = str(c.entity_path)
        n = c.to_record_batch().num_rows
        if c.is_static:
            out[(e, "static")] += 0  # static rows replace each other; count the entity only
        else:
            for t in c.timeline_names:
                out[(e, t)] += n
    return out


def blueprint_views(path):
    """The views (`/view/<id>` entities with a class) in the blueprint stores of `path`."""
    from rerun.experimental import RrdReader
    reader = RrdReader(str(path))
    views = set()
    for store in reader.blueprints():
        for c in reader.stream(store=store).to_chunks():
            e = str(c.entity_path)
            names = c.to_record_batch().schema.names
            if e.startswith("/view/") and any(n.endswith("class_identifier") for n in names):
                views.add(e)
    return len(views)


def main():
    if len(sys.argv) != 3:
        fail("usage: check_live.py FILE.rrd LIVE.rrd")
    from pathlib import Path
    file, live = Path(sys.argv[1]), Path(sys.argv[2])
    try:
        import rerun.experimental  # noqa: F401
    except ImportError as e:
        fail(f"rerun-sdk not installed ({e})")
    a, b = rows(file), rows(live)
    ea = {e for e, _ in a}
    eb = {e for e, _ in b}
    if ea != eb:
        fail(f"entities differ: only in the file {sorted(ea - eb)[:10]}, only live "
             f"{sorted(eb - ea)[:10]}")
    diff = {k: (a[k], b[k]) for k in set(a) | set(b) if a[k] != b[k]}
    if diff:
        fail(f"rows differ (file, live): {dict(sorted(diff.items())[:10])}")
    views = blueprint_views(live)
    if views == 0:
        fail(f"{live}: no blueprint arrived")
    temporal = sum(n for (e, t), n in b.items() if t != "static")
    print(f"{live}: {len(eb)} entities and {temporal} timed rows arrived live, the same as "
          f"{file}; blueprints with {views} views arrived")


if __name__ == "__main__":
    main()
