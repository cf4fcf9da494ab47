"""Benchmark the run viewer: a 40-session run (exp3, 10 steps each) opened in headless chromium.

Run: python bench/viewer.py [--quick] [--json PATH] [--floor NAME=VALUE] [--repeats 5].

The run is recorded in symbolic mode with a scripted model that answers with reasoning and a choice, so each
step carries a prompt and a raw answer as an LLM run's do; `llmscaffold view` then renders every snapshot
(--quick: the first session's only; the page is the same). Figures, median and range over repeats:
- the page's own time to open: navigation start to the load event, the shown step's two snapshots decoded
  (issue 13's floor: 3 s or less);
- the same with the browser's start (a fresh headless chromium per open), not gated;
- seconds to write the viewer (rendering the snapshots on 2 processes), once, not gated.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gate import Gate

OPEN_FLOOR_MS = 3000.0
REPLIES = '{"replies": ["A taller tower needs a cube on top of the stack, so I pick the first.\\nSelected action ' \
          'is : 1", "Putting one cube next to another sets up a base.\\nSelected action is : 3"], "cycle": true}'
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--allow-file-access-from-files"]


def main(argv: list[str] | None = None) -> int:
    """Measure and gate."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "2 opens, snapshots of the first session only")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    gate = Gate("viewer", args)
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        print("viewer: chromium is not installed (scripts/ci_browser.sh installs it); nothing measured",
              file=sys.stderr)
        return 1
    from llmscaffold.core.cli.main import main as cli

    with tempfile.TemporaryDirectory() as d:
        db, site = Path(d) / "v.db", Path(d) / "site"
        assert cli(["run", "exp3", "--model", "scripted", "--mode", "symbolic", "--sessions", "40", "--steps", "10",
                    "--db", str(db), "--no-progress", "--policy-option", "max_reasks=0",
                    "--policy-option", f"client_options={REPLIES}"]) == 0
        t0 = time.perf_counter()
        quick = ["--max-snapshots", "10"] if args.quick else []
        assert cli(["view", "--db", str(db), "--out", str(site), *quick]) == 0
        build = time.perf_counter() - t0
        n_img = len(list((site / "img").glob("*.png")))
        page_ms, wall_s = [], []
        for k in range(2 if args.quick else args.repeats):
            url = (site / "index.html").as_uri() + f"#r0-s{(7 * k) % 40 if not args.quick else 0}-t0"
            t0 = time.perf_counter()
            dom = subprocess.run([exe, *FLAGS, f"--user-data-dir={Path(d) / f'p{k}'}", "--dump-dom", url],
                                 capture_output=True, text=True, timeout=120).stdout
            wall_s.append(time.perf_counter() - t0)
            m = re.search(r'id="loaded">loaded in (\d+) ms; steps (\d+); images (\d+) (\w+)', dom)
            if not m or m[2] != "400" or m[3] != "2" or m[4] != "ok":
                print(f"viewer: the page did not open as expected: {m[0] if m else dom[-300:]}", file=sys.stderr)
                return 1
            page_ms.append(float(m[1]))
        size_mb = (site / "index.html").stat().st_size / 1e6
    gate.figure("open_ms", f"40 x 10 steps page ({size_mb:.1f} MB), navigation start to loaded", page_ms,
                "opens", OPEN_FLOOR_MS, "<=", "ms")
    gate.figure("open_with_browser_start_s", "the same with a fresh headless chromium's start", wall_s, "opens",
                unit="s")
    gate.figure("build_s", f"llmscaffold view: {n_img} snapshots (480x360) and the page", [build], "build", unit="s")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
