#!/usr/bin/env python3
"""A report bundle as a user sees it, with tools outside Rust (issue 12).

    check_bundle.py BUNDLE_DIR
    check_bundle.py --guide GUIDE_DIR     (`geomimic guide`'s folder, issue 15)

1. The page in a real browser: headless Chromium renders `index.html`; the screenshot must not
   be blank, and every figure of `figures/*.svg` must be on the page and laid out with a size
   (measured in the browser by a script added to a copy of the page). The same check run on a
   copy of the page with one figure removed must fail: the check can fail.
2. The `.rrd` read by the Python rerun-sdk (0.36.3): DESIGN's entity paths are there, the
   timelines `phase` and `sim_time` too, and each recorded trial's trail has as many points as
   its MCAP run (read with the PyPI mcap reader) has `/robot/ee_pose` messages.

Exits 1 with a message on the first failure; a missing tool (chromium, rerun, mcap) fails too.
"""

import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib
from pathlib import Path


def fail(msg):
    print(f"check_bundle: {msg}", file=sys.stderr)
    sys.exit(1)


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    fail("chromium not found (install Debian's `chromium`)")


def browser(args, page):
    cmd = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
           "--allow-file-access-from-files", "--virtual-time-budget=5000", *args,
           page.as_uri()]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    if r.returncode != 0:
        fail(f"chromium failed on {page}: {r.stderr[-2000:]}")
    return r.stdout


def png_pixels(path):
    """(width, height, rows of RGB(A) bytes) of an 8-bit RGB or RGBA PNG."""
    data = path.read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        fail(f"{path}: not a PNG")
    pos, idat, w, h, ctype = 8, b"", 0, 0, 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            if depth != 8 or ctype not in (2, 6):
                fail(f"{path}: unsupported PNG (depth {depth}, colour type {ctype})")
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    bpp = 3 if ctype == 2 else 4
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev, i = [], bytearray(stride), 0
    for _ in range(h):
        f, line = raw[i], bytearray(raw[i + 1:i + 1 + stride])
        i += 1 + stride
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, bpp, rows


MEASURE = """
<script>
window.addEventListener('load', function () {
  var out = [];
  document.querySelectorAll('figure[data-figure]').forEach(function (f) {
    var s = f.querySelector('svg');
    var r = s ? s.getBoundingClientRect() : {width: 0, height: 0};
    out.push({figure: f.getAttribute('data-figure'), width: r.width, height: r.height,
              shapes: s ? s.querySelectorAll('path,line,polyline,polygon,circle,rect,text').length : 0});
  });
  var pre = document.createElement('pre');
  pre.id = 'geomimic-check';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>
"""


def page_problems(page, expected):
    """What is wrong with `page` in the browser: figures of `expected` missing or unsized."""
    probe = page.with_name("geomimic-check.html")
    probe.write_text(page.read_text().replace("</body>", MEASURE + "</body>"))
    try:
        dom = browser(["--dump-dom"], probe)
    finally:
        probe.unlink()
    m = re.search(r'<pre id="geomimic-check">(.*?)</pre>', dom, re.S)
    if not m:
        return ["the measuring script did not run"]
    laid = {f["figure"]: f for f in json.loads(m.group(1).replace("&quot;", '"'))}
    problems = []
    for name in expected:
        f = laid.get(name)
        if f is None:
            problems.append(f"figure `{name}` is not on the page")
        elif f["width"] < 200 or f["height"] < 100 or f["shapes"] < 20:
            problems.append(f"figure `{name}` is laid out at {f['width']:.0f} x "
                            f"{f['height']:.0f} px with {f['shapes']} shapes")
    return problems


def check_page(bundle, minimum=5):
    page = bundle / "index.html"
    expected = sorted(p.stem for p in (bundle / "figures").glob("*.svg"))
    if len(expected) < minimum:
        fail(f"{bundle}/figures: only {expected}")
    problems = page_problems(page, expected)
    if problems:
        fail(f"{page}: " + "; ".join(problems))
    with tempfile.TemporaryDirectory() as tmp:
        shot = Path(tmp) / "page.png"
        browser([f"--screenshot={shot}", "--window-size=1280,2400"], page)
        w, h, bpp, rows = png_pixels(shot)
        colours, ink = set(), 0
        for row in rows[::4]:
            for x in range(0, w * bpp, bpp * 4):
                px = row[x:x + 3]
                colours.add(px)
                if sum(px) < 600:
                    ink += 1
        sampled = (h // 4 + 1) * (w // 4 + 1)
        if len(colours) < 16 or ink < 0.01 * sampled:
            fail(f"{page}: the screenshot is blank ({len(colours)} colours, {ink} dark of "
                 f"{sampled} sampled pixels)")
        # The check must be able to fail: the same page without its first figure.
        mutilated = Path(tmp) / "index.html"
        text = page.read_text()
        text = re.sub(r'<figure id="fig-%s".*?</figure>' % expected[0], "", text, count=1,
                      flags=re.S)
        mutilated.write_text(text)
        if not page_problems(mutilated, expected):
            fail("the page check passes a page with a figure missing")
    print(f"{page}: {len(expected)} figures laid out; screenshot {w}x{h}, {len(colours)} colours")


def mcap_poses(path):
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages(topics=["/robot/ee_pose"]))


def read_rrd(rrd):
    """The chunks of `rrd`, its entities, its timelines and, for each trial's static trail
    (`/world/trials/<a>/<b>/trail`), the rows of its line strips, by trial entity."""
    from rerun.experimental import RrdReader
    chunks = RrdReader(str(rrd)).stream().to_chunks()
    entities, timelines, strips = set(), set(), {}
    for c in chunks:
        e = str(c.entity_path)
        entities.add(e)
        timelines.update(c.timeline_names)
        if re.fullmatch(r"/world/trials/[^/]+/[^/]+/trail", e) and c.is_static:
            batch = c.to_record_batch()
            for name in batch.schema.names:
                if name.endswith("LineStrips3D:strips"):
                    strips[e.removesuffix("/trail")] = batch.column(name).to_pylist()
    return chunks, entities, timelines, strips


def check_rrd(bundle):
    try:
        import pyarrow  # noqa: F401
        import rerun as rr
        from rerun.experimental import RrdReader
    except ImportError as e:
        fail(f"rerun-sdk not installed ({e})")
    if rr.__version__ != "0.36.3":
        fail(f"rerun-sdk {rr.__version__}, expected 0.36.3")
    metrics = json.loads((bundle / "metrics.json").read_text())
    rrd = bundle / f"{metrics['name']}.rrd"
    chunks, entities, timelines, strips = read_rrd(rrd)
    # One strip per trail: its points.
    trail_points = {e: sum(len(s) for row in rows for s in (row or []))
                    for e, rows in strips.items()}
    for t in ("phase", "sim_time"):
        if t not in timelines:
            fail(f"{rrd}: no `{t}` timeline (have {sorted(timelines)})")
    required = ["/world/object"]
    prefixes = ["/world/demos/", "/world/stages/", "/world/reference/", "/world/trials/",
                "/plots/"]
    for r in required:
        if r not in entities:
            fail(f"{rrd}: no entity {r}")
    for p in prefixes:
        if not any(e.startswith(p) for e in entities):
            fail(f"{rrd}: no entity under {p}")
    stages = {e for e in entities if re.fullmatch(r"/world/stages/\d+", e)}
    if len(stages) != len(metrics["stages"]):
        fail(f"{rrd}: {len(stages)} stage entities for {len(metrics['stages'])} stages")
    runs = sorted((bundle / "runs").glob("*/*.mcap"))
    if not runs:
        fail(f"{bundle}: no recorded runs")
    for run in runs:
        strategy, stem = run.parent.name, run.stem.replace("trial-", "")
        entity = f"/world/trials/{strategy}/{stem}"
        n = mcap_poses(run)
        if trail_points.get(entity) != n:
            fail(f"{rrd}: {entity} has {trail_points.get(entity)} trail points, {run} has {n} "
                 f"poses")
        for part in ("tcp", "command", "force", "robot/"):
            if not any(e.startswith(f"{entity}/{part}") for e in entities):
                fail(f"{rrd}: no {entity}/{part}")
        for q in ("phase", "stage", "system", "cost"):
            if f"/plots/{q}/{strategy}/{stem}" not in entities:
                fail(f"{rrd}: no /plots/{q}/{strategy}/{stem}")
    # Every trial starts at sim_time 0, so that strategies compare side by side.
    tcps = {}
    for c in chunks:
        e = str(c.entity_path)
        if e.startswith("/world/trials/") and e.endswith("/tcp"):
            b = c.to_record_batch()
            t = b.column("sim_time").to_pylist()
            tcps[e.removesuffix("/tcp")] = (t, [p[0] for p in b.column("Points3D:positions")
                                                .to_pylist()])
    if not tcps:
        fail(f"{rrd}: no tool centre point on sim_time")
    def seconds(x):  # a duration timeline reads back as a timedelta
        return x.total_seconds() if hasattr(x, "total_seconds") else x * 1e-9
    late = {e: seconds(t[0]) for e, (t, _) in tcps.items() if seconds(t[0]) != 0}
    if late:
        fail(f"{rrd}: trials that do not start at sim_time 0: {late}")
    # The drawn robot reaches the logged tool centre point: some link's capsule of the first
    # trial's robot ends where its TCP is, at every logged time of that trial (capsules run
    # along +z of their rotation from their translation).
    first = sorted(tcps)[0]
    times, tcp = tcps[first]
    at = dict(zip(times, tcp))
    robot = f"{first}/robot/"
    # A rigid link's length is static, its pose on sim_time; a prismatic one's length is
    # logged with its pose.
    static_lengths = {}
    for c in chunks:
        e = str(c.entity_path)
        if e.startswith(robot) and c.is_static:
            b = c.to_record_batch()
            if "Capsules3D:lengths" in b.schema.names:
                static_lengths[e] = b.column("Capsules3D:lengths").to_pylist()[-1]
    best = None
    for c in chunks:
        if not str(c.entity_path).startswith(robot) or c.is_static:
            continue
        b = c.to_record_batch()
        worst = 0.0
        n = 0
        if "Capsules3D:lengths" in b.schema.names:
            lengths = b.column("Capsules3D:lengths").to_pylist()
        else:
            lengths = [static_lengths.get(str(c.entity_path))] * b.num_rows
        for t, tr, q, ln in zip(b.column("sim_time").to_pylist(),
                                b.column("Capsules3D:translations").to_pylist(),
                                b.column("Capsules3D:quaternions").to_pylist(),
                                lengths):
            if ln is None:
                fail(f"{rrd}: {c.entity_path} has no capsule length")
            if t not in at:
                continue
            x, y, z, w = q[0]
            axis = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
            end = [tr[0][i] + ln[0] * axis[i] for i in range(3)]
            worst = max(worst, max(abs(end[i] - at[t][i]) for i in range(3)))
            n += 1
        if n == len(times) and (best is None or worst < best[0]):
            best = (worst, str(c.entity_path))
    if best is None or best[0] > 1e-4:
        fail(f"{rrd}: no robot link ends at the logged tool centre point (best {best})")
    print(f"{rrd}: {len(entities)} entities, timelines {sorted(timelines)}, "
          f"{len(runs)} trails match their runs, {best[1]} ends at the TCP "
          f"(max {best[0] * 1e3:.3f} mm over {len(times)} samples)")


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--guide":
        check_guide(Path(sys.argv[2]).resolve())
        return
    if len(sys.argv) == 3 and sys.argv[1] == "--sweep":
        # `geomimic sweep`'s folder: its page with the sweep figure.
        check_page(Path(sys.argv[2]).resolve(), minimum=1)
        return
    if len(sys.argv) != 2:
        fail("usage: check_bundle.py [--guide|--sweep] DIR")
    bundle = Path(sys.argv[1]).resolve()
    check_page(bundle)
    check_rrd(bundle)


def check_guide(bundle):
    """`geomimic guide`'s folder: its page (one figure) and `guide.rrd` (every object's shape
    and reference, one trail segment per step of each recorded run, `sim_time`, the plots)."""
    check_page(bundle, minimum=1)
    try:
        import pyarrow  # noqa: F401
        import rerun.experimental  # noqa: F401
    except ImportError as e:
        fail(f"rerun-sdk not installed ({e})")
    summary = json.loads((bundle / "guide.json").read_text())
    rrd = bundle / "guide.rrd"
    _, entities, timelines, strips = read_rrd(rrd)
    # One two-point strip per step of the trail: the number of strips.
    segments = {e: sum(len(row or []) for row in rows) for e, rows in strips.items()}
    if "sim_time" not in timelines:
        fail(f"{rrd}: no `sim_time` timeline (have {sorted(timelines)})")
    for o in summary["objects"]:
        for sub in ("shape", "reference"):
            e = f"/world/objects/{o['frame']}/{sub}"
            if e not in entities:
                fail(f"{rrd}: no entity {e}")
    if not any(e.startswith("/plots/recognised/") for e in entities):
        fail(f"{rrd}: no /plots/recognised/")
    runs = sorted((bundle / "runs").glob("*/*.mcap"))
    if not runs:
        fail(f"{bundle}: no recorded runs")
    for run in runs:
        entity = f"/world/trials/{run.parent.name}/{run.stem.replace('trial-', '')}"
        n = mcap_poses(run)
        if segments.get(entity) != n - 1:
            fail(f"{rrd}: {entity} has {segments.get(entity)} trail segments, {run} has {n} "
                 f"poses")
        for part in ("tcp", "command", "operator_force", "robot/"):
            if not any(e.startswith(f"{entity}/{part}") for e in entities):
                fail(f"{rrd}: no {entity}/{part}")
    print(f"{rrd}: {len(entities)} entities, {len(runs)} trails match their runs")


if __name__ == "__main__":
    main()
