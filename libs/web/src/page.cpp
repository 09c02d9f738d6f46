// The dashboard page: static HTML and script; every number comes from /api/*
// (charts with Debian's dygraphs, served under /js/). After each refresh the
// chart elements carry data-rows (the rows drawn) and the body data-ready, for
// the browser test and for anyone scripting the page.
namespace fgmcal::web {

const char* page_html() {
  return R"html(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>fgmcal dashboard</title>
<link rel="stylesheet" href="/js/dygraph.min.css">
<script src="/js/dygraph.min.js"></script>
<style>
  body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 0; color: #222; background: #f6f7f9; }
  header { background: #1f3b57; color: #fff; padding: 12px 24px; display: flex; align-items: baseline; gap: 24px; }
  #applied-table td { vertical-align: top; max-width: 560px; }
  #applied-table .source { font-weight: 600; }
  #applied-table .why { font-size: 12px; color: #555; }
  header h1 { font-size: 20px; margin: 0; }
  header span { font-size: 13px; color: #cfd8e3; }
  main { padding: 12px 24px 32px; max-width: 1400px; }
  section { background: #fff; border: 1px solid #dde1e6; border-radius: 6px; margin: 14px 0; padding: 10px 16px 14px; }
  h2 { font-size: 16px; margin: 4px 0 10px; }
  table { border-collapse: collapse; font-size: 13px; }
  th, td { border-bottom: 1px solid #e6e8eb; padding: 3px 10px; text-align: right; white-space: nowrap; }
  th { background: #f0f2f5; font-weight: 600; }
  td.text, th.text { text-align: left; }
  td { font-variant-numeric: tabular-nums; }
  .state { font-weight: 600; border-radius: 3px; padding: 1px 6px; }
  .running { background: #d9f2dd; color: #16602a; }
  .busy { background: #dbe9fb; color: #1a4f8b; }
  .silent { background: #fde2c8; color: #8a4300; }
  .stopped { background: #e4e6ea; color: #444; }
  .bad { color: #b00020; font-weight: 600; }
  #banner { background: #fdecea; border: 1px solid #f5c2c0; color: #8c1d18; padding: 10px 16px; border-radius: 6px; margin-top: 14px; }
  .charts { display: grid; grid-template-columns: 1fr 1fr; gap: 14px 28px; }
  .chart { width: 100%; height: 230px; }
  .legend { font-size: 12px; min-height: 18px; margin: 2px 0 0 50px; }
  .legend .dygraph-legend-line { display: inline-block; }
  .caption { font-size: 12px; color: #555; margin: 2px 0 6px; }
  .summary { font-size: 13px; margin: 0 0 8px; }
  .scroll { max-height: 300px; overflow-y: auto; }
</style>
</head>
<body>
<header><h1>fgmcal — FGM in-flight calibration</h1><span id="software"></span><span id="updated">loading…</span></header>
<main>
<div id="banner" hidden></div>
<section><h2>Services</h2>
<table id="status-table"><thead><tr><th class="text">service</th><th class="text">state</th><th>last record</th>
<th class="text">started (UTC)</th><th class="text">last unit done</th><th>units done</th><th>failed</th><th>lag [days]</th></tr></thead><tbody></tbody></table>
</section>
<section><h2>Ingest per day</h2><p class="summary" id="ingest-summary"></p>
<div class="scroll"><table id="ingest-table"><thead></thead><tbody></tbody></table></div>
</section>
<section><h2>Scalar calibration, daily parameters</h2>
<p class="caption">Deviation of each parameter from its mean over the days shown (the mean in the legend). Days whose fit is not usable are gaps. Dashed: the B-spline curve at 12:00 UTC of each day.</p>
<div class="charts">
<div><div class="caption">offsets b [nT]</div><div class="chart" id="chart-b"></div></div>
<div><div class="caption">sensitivities S [ppm]</div><div class="chart" id="chart-S"></div></div>
<div><div class="caption">non-orthogonality u [arcsec]</div><div class="chart" id="chart-u"></div></div>
<div><div class="caption">daily mean temperatures [°C]</div><div class="chart" id="chart-T"></div></div>
</div></section>
<section><h2>Euler angles (3-2-3, star tracker → FGM) per segment</h2>
<p class="caption">Deviation from the mean [arcsec] with ±1σ bands; dashed: the Euler curve at each segment's middle; the local time of the ascending node drives the ~52-day period.</p>
<div class="charts">
<div><div class="caption">α, β, γ [arcsec]</div><div class="chart" id="chart-euler"></div></div>
<div><div class="caption">magnetic local time of the ascending node [h]</div><div class="chart" id="chart-mlt"></div></div>
</div></section>
<section><h2>Latest products</h2>
<table id="products-table"><thead><tr><th class="text">date</th><th class="text">baseline / version</th><th>rows</th><th class="text">file</th><th class="text">calibration</th>
<th class="text">SHA-256</th><th class="text">written (UTC)</th></tr></thead><tbody></tbody></table>
</section>
<section><h2>What the products apply</h2>
<p class="caption">Per day, from its calibration product: the scalar calibration (the day's own fit, the curve, or the nearest usable day's) and the Euler angles over each part of the day, with the rule's reason (docs/calibration.md).</p>
<table id="applied-table"><thead><tr><th class="text">date</th><th class="text">scalar calibration</th><th class="text">Euler angles</th></tr></thead><tbody></tbody></table>
</section>
<section><h2>Failing units</h2>
<table id="failures-table"><thead><tr><th class="text">kind</th><th class="text">unit</th><th>attempts</th><th class="text">first (UTC)</th>
<th class="text">last (UTC)</th><th class="text">reason</th></tr></thead><tbody></tbody></table>
<p class="summary" id="failures-none">none</p>
</section>
</main>
<script>
"use strict";
const charts = {};
const colours = ["#1f77b4", "#d62728", "#2ca02c"];

async function get(url) {
  const r = await fetch(url, {cache: "no-store"});
  let j = null;
  try { j = await r.json(); } catch (e) { throw new Error(url + ": " + r.status); }
  if (!r.ok) throw new Error(j && j.error ? j.error : url + ": " + r.status);
  return j;
}
function cell(tr, text, cls) {
  const td = document.createElement("td");
  td.textContent = text;
  if (cls) td.className = cls;
  tr.appendChild(td);
  return td;
}
function rows(tbody, list, fill) {
  tbody.replaceChildren();
  for (const x of list) { const tr = document.createElement("tr"); fill(tr, x); tbody.appendChild(tr); }
}
function age(s) {
  if (s === null || s === undefined) return "-";
  if (s < 120) return s.toFixed(0) + " s ago";
  if (s < 7200) return (s / 60).toFixed(0) + " min ago";
  return (s / 3600).toFixed(1) + " h ago";
}
function mean(values) {
  const v = values.filter(x => x !== null && isFinite(x));
  return v.length ? v.reduce((a, b) => a + b, 0) / v.length : 0;
}
function dayDate(d) { return new Date(d + "T12:00:00Z"); }
function midDate(a, b) { return new Date((Date.parse(a) + Date.parse(b)) / 2); }

// Axis labels with three significant digits, no exponent for the small deviations.
function tick(v) { return Number(v.toPrecision(3)).toString(); }

function draw(id, data, labels, extra) {
  const el = document.getElementById(id);
  // The legend under the chart, never over the data.
  let legend = document.getElementById(id + "-legend");
  if (!legend) {
    legend = document.createElement("div");
    legend.id = id + "-legend"; legend.className = "legend";
    el.insertAdjacentElement("afterend", legend);
  }
  const opts = Object.assign({labels: labels, colors: colours, drawPoints: true, pointSize: 2.5, strokeWidth: 1.2,
    connectSeparatedPoints: false, legend: "always", labelsDiv: legend, labelsSeparateLines: false,
    gridLineColor: "#e3e3e3", axisLabelFontSize: 11, labelsUTC: true, labelsKMB: false, xRangePad: 14, yRangePad: 8,
    axes: {y: {axisLabelFormatter: tick, axisLabelWidth: 60}}}, extra || {});
  if (!window.Dygraph) { el.textContent = "dygraphs (Debian's libjs-dygraphs) is not installed on the server"; return; }
  if (data.length === 0) { el.textContent = "no data stored yet"; el.dataset.rows = "0"; return; }
  if (charts[id]) charts[id].updateOptions(Object.assign({file: data}, opts));
  else { el.textContent = ""; charts[id] = new Dygraph(el, data, opts); }
  el.dataset.rows = String(charts[id].numRows());
}

// Rows of two series on one time axis (the daily points and the curve's), by time.
function merged(a, b, width) {
  const at = new Map();
  for (const r of a) at.set(+r[0], [r[0]].concat(r.slice(1), Array(width).fill(null)));
  for (const r of b) {
    const row = at.get(+r[0]) || [r[0]].concat(Array(width).fill(null), Array(width).fill(null));
    for (let k = 0; k < width; ++k) row[1 + width + k] = r[1 + k];
    at.set(+r[0], row);
  }
  return Array.from(at.values()).sort((x, y) => x[0] - y[0]);
}

function scalarCharts(days, curve) {
  const groups = [["b", "offsets_nT", 1, "nT"], ["S", "sensitivities", 1e6, "ppm"], ["u", "nonorthogonality_deg", 3600, "arcsec"]];
  for (const [g, key, scale, unit] of groups) {
    const means = [0, 1, 2].map(k => mean(days.map(d => d.usable && d[key] ? d[key][k] : null)));
    const rowsOf = ds => ds.map(d => [dayDate(d.date)].concat([0, 1, 2].map(k =>
        d.usable && d[key] ? (d[key][k] - means[k]) * scale : null)));
    const fmt = g === "S" ? (m => m.toFixed(8)) : g === "b" ? (m => m.toFixed(3) + " nT") : (m => m.toFixed(5) + "°");
    const labels = [0, 1, 2].map(k => g + (k + 1) + " (" + fmt(means[k]) + ")");
    // The daily fits as points and lines, the curve (12:00 UTC of each day) dashed, same colours.
    const curveLabels = [0, 1, 2].map(k => g + (k + 1) + " curve");
    const series = {};
    for (const l of curveLabels) series[l] = {strokePattern: [6, 3], drawPoints: false, strokeWidth: 1.2};
    draw("chart-" + g, merged(rowsOf(days), rowsOf(curve), 3), ["date"].concat(labels, curveLabels),
         {ylabel: unit, series: series, colors: colours.concat(colours)});
  }
  const t = days.map(d => [dayDate(d.date), d.mean_temperature_sensor_degC ?? null, d.mean_temperature_electronics_degC ?? null]);
  draw("chart-T", t, ["date", "sensor", "electronics"], {ylabel: "°C"});
}

function eulerCharts(segs, curve) {
  const means = [0, 1, 2].map(k => mean(segs.map(s => s.usable && s.euler_deg ? s.euler_deg[k] : null)));
  const rowsOf = ss => ss.map(s => [midDate(s.start_utc, s.end_utc)].concat([0, 1, 2].map(k =>
      s.usable && s.euler_deg ? [(s.euler_deg[k] - means[k]) * 3600, (s.sigma_correlated_arcsec || s.sigma_arcsec)[k]] : [null, null])));
  // The segments with their σ bands, the curve at each segment's middle dashed with its own.
  const curveLabels = ["α curve", "β curve", "γ curve"];
  const series = {};
  for (const l of curveLabels) series[l] = {strokePattern: [6, 3], drawPoints: false, strokeWidth: 1.2};
  draw("chart-euler", merged(rowsOf(segs), rowsOf(curve), 3), ["time", "α (" + means[0].toFixed(6) + "°)", "β (" + means[1].toFixed(6) + "°)",
       "γ (" + means[2].toFixed(6) + "°)"].concat(curveLabels),
       {errorBars: true, sigma: 1, ylabel: "arcsec", series: series, colors: colours.concat(colours)});
  const m = segs.map(s => [midDate(s.start_utc, s.end_utc), s.ascending_node_mlt_h ?? null]);
  draw("chart-mlt", m, ["time", "MLT of ascending node"], {ylabel: "h", valueRange: [0, 24], colors: ["#555555"],
       strokeWidth: 0, pointSize: 3});
}

function statusTable(st) {
  const lag = st.lag_days || {};
  rows(document.querySelector("#status-table tbody"), st.services, (tr, s) => {
    cell(tr, s.service, "text");
    const td = cell(tr, "", "text");
    const span = document.createElement("span");
    span.className = "state " + s.state; span.textContent = s.state; td.appendChild(span);
    cell(tr, age(s.heartbeat_age_s));
    cell(tr, s.started_utc.replace("T", " ").replace("Z", ""), "text");
    cell(tr, s.last_unit ? s.last_unit_kind + " " + s.last_unit : "-", "text");
    cell(tr, s.units_done);
    cell(tr, s.units_failed, s.units_failed > 0 ? "bad" : "");
    const key = s.service === "products" ? "products" : s.service;
    cell(tr, key in lag ? lag[key] : "-", (lag[key] || 0) > 1 ? "bad" : "");
  });
  // The database by its file name (the whole path on hover): no machine's folders on the page.
  const sw = document.getElementById("software");
  sw.textContent = st.software + " · " + String(st.database).split("/").pop();
  sw.title = st.database;
}

function ingestTable(days) {
  const apids = ["FGM", "CDSM", "ASC", "GPS", "VFM", "HK"];
  const reasons = new Set();
  for (const d of days) for (const [k, v] of Object.entries(d.rejected || {})) if (v > 0) reasons.add(k);
  const rs = Array.from(reasons).sort();
  const head = document.querySelector("#ingest-table thead");
  head.replaceChildren();
  const htr = document.createElement("tr");
  for (const h of ["date", "complete"].concat(apids, ["duplicates", "gaps"], rs.map(r => "rejected: " + r))) {
    const th = document.createElement("th"); th.textContent = h; if (h === "date" || h === "complete") th.className = "text"; htr.appendChild(th);
  }
  head.appendChild(htr);
  rows(document.querySelector("#ingest-table tbody"), days.slice().reverse(), (tr, d) => {
    cell(tr, d.date, "text"); cell(tr, d.complete ? "yes" : "no", "text");
    let dup = 0, gaps = 0;
    for (const a of apids) { const c = (d.apids || {})[a] || {}; cell(tr, c.valid ?? 0); dup += c.duplicates || 0; gaps += c.gaps || 0; }
    cell(tr, dup); cell(tr, gaps);
    for (const r of rs) { const n = (d.rejected || {})[r] || 0; cell(tr, n, n > 0 ? "bad" : ""); }
  });
  let valid = 0, rejected = 0;
  for (const d of days) {
    for (const a of apids) valid += ((d.apids || {})[a] || {}).valid || 0;
    for (const v of Object.values(d.rejected || {})) rejected += v;
  }
  document.getElementById("ingest-summary").textContent = days.length + " days, " + days.filter(d => d.complete).length +
      " complete; " + valid.toLocaleString("en") + " packets accepted, " + rejected.toLocaleString("en") + " rejected";
}

function appliedTable(as) {
  const names = {own_fit: "the day's own fit", curve: "the curve", curve_end: "the curve's end, held", nearest_fit: "the nearest fit", none: "none"};
  const latest = as.slice().reverse().slice(0, 15);
  rows(document.querySelector("#applied-table tbody"), latest, (tr, a) => {
    cell(tr, a.date, "text");
    if (a.unreadable) { cell(tr, a.unreadable, "text"); cell(tr, "", "text"); return; }
    // The source in bold, the rule's reason under it.
    const said = (td, source, why, span) => {
      const b = document.createElement("div"); b.className = "source";
      b.textContent = (span ? span + ": " : "") + (names[source] || source); td.appendChild(b);
      const w = document.createElement("div"); w.className = "why"; w.textContent = why; td.appendChild(w);
    };
    said(cell(tr, "", "text"), a.scalar.source, a.scalar.why, "");
    const eu = cell(tr, "", "text");
    const hours = s => Math.round(s.from_s / 3600) + "–" + Math.round(s.to_s / 3600) + " h";
    for (const s of a.euler.spans) said(eu, s.source, s.why, a.euler.spans.length > 1 ? hours(s) : "");
  });
}

function productsTable(ps) {
  const latest = ps.slice().reverse().slice(0, 15);
  rows(document.querySelector("#products-table tbody"), latest, (tr, p) => {
    cell(tr, p.date, "text"); cell(tr, p.baseline + " / " + p.file_version, "text"); cell(tr, p.rows.toLocaleString("en"));
    const td = cell(tr, "", "text"); const a = document.createElement("a");
    a.href = "/products/" + p.date; a.textContent = p.path.split("/").pop(); td.appendChild(a);
    const cal = cell(tr, "", "text");
    for (const f of (p.files || []).filter(f => f.kind === "calibration_cdf" || f.kind === "calibration_json")) {
      const l = document.createElement("a"); l.href = "/products/" + p.date + "/" + f.name;
      l.textContent = f.kind === "calibration_cdf" ? "CDF" : "JSON"; l.title = f.name;
      if (cal.childNodes.length) cal.appendChild(document.createTextNode(" "));
      cal.appendChild(l);
    }
    cell(tr, p.sha256.slice(0, 16) + "…", "text"); cell(tr, p.written_utc.replace("T", " ").replace("Z", ""), "text");
  });
}

function failuresTable(fs) {
  rows(document.querySelector("#failures-table tbody"), fs, (tr, f) => {
    cell(tr, f.kind, "text"); cell(tr, f.unit, "text"); cell(tr, f.attempts); cell(tr, f.first_utc, "text");
    cell(tr, f.last_utc, "text"); cell(tr, f.reason, "text");
  });
  document.getElementById("failures-none").hidden = fs.length > 0;
}

async function refresh() {
  const banner = document.getElementById("banner");
  try {
    const [st, scalar, euler, ingest, products, failures, applied, scalarCurve, eulerCurve] = await Promise.all(
        ["/api/status", "/api/scalar", "/api/euler", "/api/ingest", "/api/products", "/api/failures", "/api/applied",
         "/api/scalar_curve", "/api/euler_curve"].map(get));
    // A damaged record comes as {unreadable: why}: named in the banner, left out of the charts and tables.
    const readable = rows => rows.filter(r => !("unreadable" in r));
    const bad = st.unreadable_records || [];
    banner.textContent = bad.length ? "Records that cannot be read (shown without them): " + bad.join("; ") : "";
    banner.hidden = bad.length === 0;
    statusTable(st); ingestTable(readable(ingest)); scalarCharts(readable(scalar), readable(scalarCurve));
    eulerCharts(readable(euler), readable(eulerCurve));
    productsTable(readable(products)); appliedTable(applied); failuresTable(failures);
    document.getElementById("updated").textContent = "updated " + new Date().toISOString().slice(0, 19).replace("T", " ") + " UTC";
    document.body.dataset.ready = "true";
    // The page's height once filled, for a screenshot of all of it (tools/run-main.sh).
    document.body.dataset.pageHeight = String(Math.ceil(document.documentElement.scrollHeight));
  } catch (e) {
    banner.textContent = "The pipeline database cannot be read now: " + e.message + ". Retrying every 15 s.";
    banner.hidden = false;
    document.body.dataset.ready = "error";
  }
}
refresh();
setInterval(refresh, 15000);
</script>
</body>
</html>
)html";
}

}  // namespace fgmcal::web
