"""The service-path rows of docs/BENCHMARKS.md (issue 12), read from the files
scripts/bench_services.sh writes: `ctree bench decide` JSON per run and the training jobs'
wall seconds. Used by scripts/bench.sh; also writes docs/benchmarks/p99_vs_robots.svg."""
import json
import os

P99_BOUND_MS = 100.0
HOP_ORDER = [
    "ingest (decode, crop, resize)", "frame ready -> gateway", "gateway -> policy call", "policy -> concept call",
    "concept: decode", "concept: encoder", "concept: concept layer", "tree", "store decision",
    "command record (PENDING)", "command -> controller",
]


def _seconds(work, name):
    path = os.path.join(work, name + ".seconds")
    return float(open(path).read()) if os.path.exists(path) else None


def _ms(x):
    return "%.1f ms" % x if x >= 1 else "%.2f ms" % x


class Rows:
    def __init__(self, work, status):
        self.work, self.status = work, status
        self.runs = {}
        for f in sorted(os.listdir(work)):
            if f.endswith(".json") and f.startswith(("decide_", "policy_")):
                with open(os.path.join(work, f)) as fh:
                    self.runs[f[:-5]] = json.load(fh)
        self.fleet = sorted((r["robots"], r) for n, r in self.runs.items() if n.startswith("decide_classic_")
                            and not n.endswith("unstored"))
        self.policy = sorted((r["robots"], r) for n, r in self.runs.items() if n.startswith("policy_"))
        self.table = self._table()
        self.notes = self._notes()

    @staticmethod
    def holds(r):
        return r["errors"] == 0 and r["decisions"] > 0 and r["end_to_end_ms"]["p99"] <= P99_BOUND_MS

    def _largest(self, runs):
        ok = [n for n, r in runs if self.holds(r)]
        return max(ok) if ok else 0

    def _e2e(self, name):
        r = self.runs.get(name)
        if r is None:
            return None, "not measured"
        e = r["end_to_end_ms"]
        return r, "p50 %s / p99 %s (%d decisions, %d errors)" % (_ms(e["p50"]), _ms(e["p99"]), e["n"], r["errors"])

    def _table(self):
        st, rows = self.status, []
        cold, cached, resnet = (_seconds(self.work, n) for n in ("train_cold", "train_cached", "train_resnet18"))
        if cold is not None and cached is not None:
            rows.append(("training job over RPC, Heat-Bread (5 recorded episodes, 1,750 window frames, 1000 steps), "
                         "classic encoder: features cached / cold", "≤ 10 s / reported",
                         "%.1f s / %.1f s" % (cached, cold), "—", "—", st(cached <= 10)))
        if resnet is not None:
            rows.append(("the same job with ResNet-18 (random weights, 224×224, global pooling), features cold", "reported",
                         "%.1f s" % resnet, "—", "—", "reported"))
        one, text = self._e2e("decide_classic_1")
        rows.append(("decision over gRPC, frame written to the camera stream → command at the controller, classic, "
                     "one robot at 10 Hz, frames stored (synchronous=FULL)", "p50 ≤ 5 ms, p99 ≤ 10 ms", text, "—", "—",
                     st(one is not None and one["end_to_end_ms"]["p50"] <= 5 and one["end_to_end_ms"]["p99"] <= 10)))
        raw, text = self._e2e("decide_classic_1_unstored")
        rows.append(("the same, frames not stored (the decision does not wait for the store)",
                     "p50 ≤ 5 ms, p99 ≤ 10 ms", text, "—", "—",
                     st(raw is not None and raw["end_to_end_ms"]["p50"] <= 5 and raw["end_to_end_ms"]["p99"] <= 10)))
        res, text = self._e2e("decide_resnet18_1")
        rows.append(("the same with ResNet-18 (224×224 input, frames stored)", "p99 ≤ 60 ms", text, "—", "—",
                     st(res is not None and res["end_to_end_ms"]["p99"] <= 60)))
        n = self._largest(self.fleet)
        tried = ", ".join(str(k) for k, _ in self.fleet)
        rows.append(("simulated robots at 10 Hz through the whole path, 0 errors and p99 ≤ 100 ms (tried %s)" % tried,
                     "≥ 32", "%d robots" % n, "—", "—", st(n >= 32)))
        n = self._largest(self.policy)
        tried = ", ".join(str(k) for k, _ in self.policy)
        rows.append(("the policy service alone, same bound (tried %s)" % tried, "≥ 64", "%d robots" % n, "—", "—",
                     st(n >= 64)))
        best = max((r["frames_stored"] / r["wall_s"], r) for _, r in self.fleet) if self.fleet else None
        if best:
            rate, r = best
            rows.append(("store: frames per second ingested with durable commits (synchronous=FULL; frame file and its "
                         "directory fsync'd before the row commits)", "reported",
                         "%.0f frames/s (%d robots; %d stored, %d dropped by ingest's queue)"
                         % (rate, r["robots"], r["frames_stored"], r["frames_dropped"]), "—", "—", "reported"))
        return rows

    def _hops_line(self, r):
        h = r["hops_ms"]
        top = sorted(((v["p50"], k) for k, v in h.items()), reverse=True)[:3]
        return ", ".join("%s %s" % (k, _ms(p)) for p, k in top)

    def _notes(self):
        out = []
        one = self.runs.get("decide_classic_1")
        raw = self.runs.get("decide_classic_1_unstored")
        if one:
            out.append("* **One robot's decision.** The largest hops at p50 with frames stored: %s; with frames not "
                       "stored: %s. The decision does not wait for the store (the store links it to its frame "
                       "later), but with frames stored ingest's writer (PNG encode, PutFrame, the fsyncs of "
                       "synchronous=FULL) shares the two cores with it. The policy call holds the concept call, "
                       "the decision's durable commit (\"store decision\") and two 196 KB frame copies over "
                       "gRPC; the command waits for its PENDING record (nothing moves unrecorded). The ingest "
                       "hop is the paper's preprocessing of a 1280×720 frame (copy, centre crop, area resize to "
                       "256×256). What would close the gap, not built: the decision and command records "
                       "committed together, the frame handed to the policy without a copy (one process, or "
                       "shared memory), and the concept layer inside the policy service.\n"
                       % (self._hops_line(one), self._hops_line(raw) if raw else "not measured"))
        res = self.runs.get("decide_resnet18_1")
        if res:
            out.append("* **ResNet-18 decision.** Its largest hops at p50: %s (OpenCV 4.6 dnn on these cores).\n"
                       % self._hops_line(res))
        bad = [(n, r) for n, r in self.fleet if not self.holds(r)]
        if bad:
            n, r = bad[0]
            out.append("* **Fleet.** The first size that breaks the bound, %d robots: %d errors, p99 %s; its largest "
                       "hops at p50: %s; ingest's queue dropped %d of the frames it should have stored and the bench's "
                       "cameras missed %d ticks. The robots run on the same two cores as the stack: each streams raw "
                       "1280×720 frames (2.76 MB) at 10 Hz, so %d robots write %.0f MB/s into ingest over loopback gRPC, "
                       "which preprocesses each (crop, area resize) and PNG-encodes the episode's frames for the store. "
                       "The end-to-end time also holds the time from the camera's write until ingest reads the frame, "
                       "which no hop records: the stream's transport and, while the store's queue is full, ingest's "
                       "back-pressure wait (up to 200 ms per frame before it drops the oldest queued one).\n"
                       % (n, r["errors"], _ms(r["end_to_end_ms"]["p99"]), self._hops_line(r), r["frames_dropped"],
                          r["ticks_missed"], n, n * 10 * 2.7648))
        pol = [(n, r) for n, r in self.policy if not self.holds(r)]
        if pol:
            n, r = pol[0]
            out.append("* **Policy alone.** At %d robots it answers %.0f decisions/s of the %d asked (p99 %s); its "
                       "largest hops at p50: %s. The store commits decisions in groups (one synchronous=FULL "
                       "commit for every decision that queued meanwhile, docs/STORE.md \"Group commit\"), so the "
                       "store decision hop holds one fsync and the wait for the batch before it.\n"
                       % (n, r["decisions_per_s"], n * 10, _ms(r["end_to_end_ms"]["p99"]), self._hops_line(r)))
        return "".join(out)

    def sections(self, seconds):
        s = ["\n## Every `ctree bench decide` run (%d s each)\n\n" % seconds,
             "| run | robots | decisions/s | errors | end to end p50 / p99 / max | frames stored / dropped |\n",
             "|---|---|---|---|---|---|\n"]
        for name, r in sorted(self.runs.items(), key=lambda kv: (kv[1]["path"], kv[0].count("_"), kv[1]["robots"])):
            e = r["end_to_end_ms"]
            s.append("| %s | %d | %.1f | %d | %s / %s / %s | %s |\n" % (
                name, r["robots"], r["decisions_per_s"], r["errors"], _ms(e["p50"]), _ms(e["p99"]), _ms(e["max"]),
                "%d / %d" % (r["frames_stored"], r["frames_dropped"]) if r["path"] == "whole" else "—"))
        picks = [n for n in ("decide_classic_1", "decide_classic_1_unstored", "decide_resnet18_1") if n in self.runs]
        if self.fleet:
            picks.append("decide_classic_%d" % self.fleet[-1][0])
        if self.policy:
            picks.append("policy_%d" % self.policy[-1][0])
        s.append("\n## Where the time goes, hop by hop (p50 / p99, ms; DecisionTimings, `ctree audit --timings`)\n\n")
        s.append("| hop | " + " | ".join(picks) + " |\n|---|" + "---|" * len(picks) + "\n")
        for hop in HOP_ORDER:
            cells = []
            for n in picks:
                v = self.runs[n]["hops_ms"].get(hop)
                cells.append("%.2f / %.2f" % (v["p50"], v["p99"]) if v and v["p99"] > 0 else "—")
            s.append("| %s | %s |\n" % (hop, " | ".join(cells)))
        s.append("\n![p99 against robots](benchmarks/p99_vs_robots.svg)\n")
        return "".join(s)

    def write_plot(self, path):
        series = [("whole path", self.fleet, "#1f77b4"), ("policy alone", self.policy, "#d62728")]
        xs = [n for _, runs, _ in series for n, _ in runs] or [1]
        ys = [r["end_to_end_ms"]["p99"] for _, runs, _ in series for _, r in runs] + [P99_BOUND_MS]
        w, h, m = 560, 320, 50
        xmax, ymax = max(xs) * 1.1, max(ys) * 1.15

        def pt(x, y):
            return m + (w - 2 * m) * x / xmax, h - m - (h - 2 * m) * y / ymax
        svg = ['<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif" '
               'font-size="11">' % (w, h), '<rect width="100%" height="100%" fill="white"/>']
        x0, y0 = pt(0, 0)
        x1, y1 = pt(xmax, ymax)
        svg.append('<line x1="%g" y1="%g" x2="%g" y2="%g" stroke="black"/>' % (x0, y0, x1, y0))
        svg.append('<line x1="%g" y1="%g" x2="%g" y2="%g" stroke="black"/>' % (x0, y0, x0, y1))
        step = float("%.1g" % (ymax / 4))
        for k in range(1, 5):
            tx, ty = pt(0, k * step)
            if k * step < ymax:
                svg.append('<text x="%g" y="%g" text-anchor="end">%g</text>' % (tx - 4, ty + 4, k * step))
        bx, by = pt(0, P99_BOUND_MS)
        svg.append('<line x1="%g" y1="%g" x2="%g" y2="%g" stroke="gray" stroke-dasharray="4"/>' % (bx, by, x1, by))
        svg.append('<text x="%g" y="%g" fill="gray">p99 bound %g ms</text>' % (bx + 4, by - 4, P99_BOUND_MS))
        for name, runs, colour in series:
            pts = [pt(n, r["end_to_end_ms"]["p99"]) for n, r in runs]
            if pts:
                svg.append('<polyline fill="none" stroke="%s" stroke-width="2" points="%s"/>'
                           % (colour, " ".join("%g,%g" % p for p in pts)))
                for (px, py), (n, _) in zip(pts, runs):
                    svg.append('<circle cx="%g" cy="%g" r="3" fill="%s"/>' % (px, py, colour))
                    svg.append('<text x="%g" y="%g" text-anchor="middle">%d</text>' % (px, y0 + 14, n))
                svg.append('<text x="%g" y="%g" fill="%s">%s</text>' % (pts[-1][0] - 60, pts[-1][1] - 8, colour, name))
        svg.append('<text x="%g" y="%g" text-anchor="middle">robots at 10 Hz</text>' % ((x0 + x1) / 2, h - 12))
        svg.append('<text x="14" y="%g" transform="rotate(-90 14 %g)" text-anchor="middle">p99, ms</text>'
                   % ((y0 + y1) / 2, (y0 + y1) / 2))
        svg.append("</svg>\n")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write("\n".join(svg))
