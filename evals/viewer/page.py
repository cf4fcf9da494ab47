"""The viewer page's HTML, CSS and script (no external resources); the data replaces /*DATA*/null."""

PAGE = r"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>llmscaffold runs</title>
<style>
body{font:14px system-ui,sans-serif;margin:0;display:flex;height:100vh;color:#222}
nav{width:260px;overflow:auto;border-right:1px solid #ccc;padding:8px;background:#f6f6f6}
nav a{display:block;color:#135;text-decoration:none;padding:1px 4px}nav a.on{background:#cde}
main{flex:1;overflow:auto;padding:12px}
.pics{display:flex;gap:8px}.pics figure{margin:0}.pics img{width:480px;height:360px;background:#ddd;border:1px solid #ccc}
pre{white-space:pre-wrap;background:#f3f3f3;padding:6px;max-height:240px;overflow:auto}
table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px}tr.chosen{background:#ffe9a8}
.key{color:#777}#benchview{display:none}td.hit{background:#d8f0d0}td.miss{background:#f6dcdc}
.src{color:#777;font-size:12px}
</style></head><body>
<nav id="nav"></nav>
<main><div id="stepview"><div class="key">keys: &rarr; / j next step, &larr; / k previous step</div>
<h2 id="title"></h2><div class="pics"><figure><img id="before" alt="before"><figcaption>before</figcaption></figure>
<figure><img id="after" alt="after"><figcaption>after</figcaption></figure></div>
<p id="action"></p><p id="outcome"></p>
<h3>Candidates (symbolic consequences)</h3><table id="cands"></table>
<h3>Relations before</h3><ul id="relb"></ul><h3>Relations after</h3><ul id="rela"></ul>
<h3>Parsed choice</h3><pre id="choice"></pre><h3>Raw answer</h3><pre id="raw"></pre>
<h3>Prompt</h3><pre id="prompt"></pre></div>
<div id="benchview"><h2 id="btitle"></h2><p class="key">each cell: the model's choice, what it does and who says so
(physics re-executed, the item's physics label, or the symbolic model); green: a best choice</p>
<table id="btable"></table></div><p id="selftest"></p><p id="loaded"></p></main>
<script>
const DATA = /*DATA*/null;
const flat = [], BENCH = DATA.bench || [];
DATA.runs.forEach((r, ri) => r.sessions.forEach(s => s.steps.forEach(t => flat.push({ri, run: r, s: s.index, t}))));
let cur = 0;
const $ = id => document.getElementById(id);
function text(id, v) { $(id).textContent = v == null ? "" : String(v); }
function list(id, items) { const ul = $(id); ul.innerHTML = ""; items.forEach(x => { const li = document.createElement("li"); li.textContent = x; ul.appendChild(li); }); }
function key(i) { const f = flat[i]; return "r" + f.ri + "-s" + f.s + "-t" + f.t.step; }
function nav() {
  const n = $("nav"); n.innerHTML = "";
  if (BENCH.length) { const h = document.createElement("h4"); h.textContent = "Bench results"; n.appendChild(h); }
  BENCH.forEach((b, i) => { const a = document.createElement("a"); a.href = "#bench-" + i; a.id = "nav-bench-" + i;
    a.textContent = b.suite + " (" + b.items.length + " items, " + b.models.length + " models)"; n.appendChild(a); });
  let last = null;
  flat.forEach((f, i) => {
    if (last !== f.ri + ":" + f.s) {
      if (!last || last.split(":")[0] != f.ri) { const h = document.createElement("h4"); h.textContent = f.run.name + " " + f.run.id; n.appendChild(h); }
      const h = document.createElement("div"); h.textContent = "session " + f.s; n.appendChild(h); last = f.ri + ":" + f.s;
    }
    const a = document.createElement("a"); a.href = "#" + key(i); a.id = "nav-" + i;
    a.textContent = "step " + (f.t.step + 1) + ": height " + f.t.height_after; n.appendChild(a);
  });
}
function cell(answers) {
  const td = document.createElement("td");
  (answers || []).forEach(x => {
    const d = document.createElement("div");
    d.textContent = (x.choice == null ? "no choice" : "choice " + x.choice + (x.action ? ": " + x.action : "")) + " \u2014 " + x.text;
    const s = document.createElement("span"); s.className = "src"; s.textContent = " [" + x.source + "]"; d.appendChild(s);
    td.appendChild(d);
  });
  if (answers && answers.length) td.className = answers.every(x => x.hit) ? "hit" : "miss";
  return td;
}
function showBench(i) {
  const b = BENCH[i]; $("stepview").style.display = "none"; $("benchview").style.display = "block";
  document.querySelectorAll("nav a.on").forEach(a => a.classList.remove("on")); $("nav-bench-" + i).classList.add("on");
  text("btitle", "bench " + b.bench_id + " / suite " + b.suite);
  const tb = $("btable"); tb.innerHTML = "";
  const head = document.createElement("tr");
  ["item", ...b.models].forEach(h => { const th = document.createElement("th"); th.textContent = h; head.appendChild(th); });
  tb.appendChild(head);
  b.items.forEach(it => {
    const tr = document.createElement("tr"); tr.id = "item-" + it.id;
    const td = document.createElement("td"); td.textContent = it.id; if (it.objects) td.title = it.objects; tr.appendChild(td);
    b.models.forEach(m => tr.appendChild(cell(it.cells[m])));
    tb.appendChild(tr);
  });
}
function show(i) {
  $("stepview").style.display = "block"; $("benchview").style.display = "none";
  if (!flat.length) { text("title", "no steps recorded"); return; }
  cur = Math.max(0, Math.min(flat.length - 1, i));
  const f = flat[cur], t = f.t;
  document.querySelectorAll("nav a.on").forEach(a => a.classList.remove("on"));
  const a = $("nav-" + cur); a.classList.add("on"); a.scrollIntoView({block: "nearest"});
  text("title", "run " + f.run.id + " / session " + f.s + " / step " + (t.step + 1));
  for (const w of ["before", "after"]) {
    const img = $(w); const src = t["img_" + w]; if (src) img.src = src; else img.removeAttribute("src");
    img.nextElementSibling.textContent = w + (src ? "" : " (no snapshot rendered for this step)");
  }
  text("action", "action: " + (t.action || "none"));
  text("outcome", "outcome: " + t.status + (t.fell ? ", fell" : "") + "; tower height " + t.height_before + " -> " + t.height_after + " (" + t.mode + ")");
  const tb = $("cands"); tb.innerHTML = "<tr><th>#</th><th>action</th><th>height after</th><th>falls</th><th>status</th></tr>";
  t.candidates.forEach(c => {
    const tr = document.createElement("tr");
    if (t.choice && t.choice.index === c.n) tr.className = "chosen";
    [c.n, c.sentence, c.height_after, (c.falls || []).join(", ") || (c.fell ? "it falls" : ""), c.error || c.status].forEach(v => { const td = document.createElement("td"); td.textContent = v == null ? "" : v; tr.appendChild(td); });
    tb.appendChild(tr);
  });
  list("relb", t.relations_before); list("rela", t.relations_after);
  text("choice", t.choice ? "candidate " + t.choice.index + "\n" + t.choice.reasoning : (t.parse_error || "no parsed choice") + (t.fallback ? " (fallback: " + t.fallback + ")" : ""));
  text("raw", t.raw); text("prompt", t.prompt);
  if (location.hash !== "#" + key(cur)) history.replaceState(null, "", "#" + key(cur));
}
function fromHash() { const h = location.hash.slice(1); const i = flat.findIndex((_, k) => key(k) === h); return i < 0 ? 0 : i; }
function route() {
  const m = /^#bench-(\d+)$/.exec(location.hash);
  if (m && BENCH[+m[1]]) showBench(+m[1]); else if (!flat.length && BENCH.length) showBench(0); else show(fromHash());
}
document.addEventListener("keydown", e => {
  if (e.key === "ArrowRight" || e.key === "j") show(cur + 1);
  else if (e.key === "ArrowLeft" || e.key === "k") show(cur - 1);
});
window.addEventListener("hashchange", route);
nav(); route();
// how long the page took to open: navigation start to the load event (the shown snapshots decoded)
window.addEventListener("load", () => {
  const imgs = ["before", "after"].map($).filter(im => im.getAttribute("src"));
  const ok = imgs.every(im => im.complete && im.naturalWidth > 0);
  text("loaded", "loaded in " + Math.round(performance.now()) + " ms; steps " + flat.length + "; images " + imgs.length + (ok ? " ok" : " broken"));
});
if (new URLSearchParams(location.search).get("selftest") === "1" && flat.length && !location.hash.startsWith("#bench-")) {
  const start = cur, press = k => document.dispatchEvent(new KeyboardEvent("keydown", {key: k}));
  const res = [], d = cur < flat.length - 1 ? 1 : -1, n = flat.length < 2 ? 0 : d;  // the last step steps back
  press(d > 0 ? "j" : "k"); res.push(cur === start + n);
  press(d > 0 ? "ArrowLeft" : "ArrowRight"); res.push(cur === start);
  press(d > 0 ? "ArrowRight" : "ArrowLeft"); res.push(cur === start + n);
  press(d > 0 ? "k" : "j"); res.push(cur === start && $("title").textContent.includes("step " + (flat[start].t.step + 1)));
  text("selftest", "selftest: " + (res.every(Boolean) ? "pass" : "fail " + JSON.stringify(res)));
}
</script></body></html>
"""
