// The dashboard page: everything arrives over one websocket (the server pushes; nothing here
// polls). Buttons POST to /api/*; their results come back over the websocket.
"use strict";
const $ = id => document.getElementById(id);
const WINDOW_S = 5;                      // angle plot span
const dash = {plots: {}, buf: {}, scene: {stations: [], objects: []}, latency: [], poses: 0,
              motorPlot: null, stepPlot: null, lastPose: {}};
window.dash = dash;                      // tests read the page's state from here

function esc(s) { return String(s).replace(/[&<>]/g, c => ({"&": "&amp;", "<": "&lt;", ">": "&gt;"})[c]); }
function hex(v) { return v == null ? "-" : "0x" + (v >>> 0).toString(16).toUpperCase().padStart(8, "0"); }
function fmt(v, d) { return v == null ? "-" : Number(v).toFixed(d); }

function showError(text) {
  const d = document.createElement("div");
  d.className = "error"; d.textContent = text;
  $("errors").prepend(d);
  while ($("errors").children.length > 5) $("errors").lastChild.remove();
}

async function post(url, body, isForm) {
  const r = await fetch(url, isForm ? {method: "POST", body} :
    {method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body || {})});
  return r.json().catch(() => ({}));   // errors are pushed over the websocket as well
}

function ootxTable(ootx, bus) {
  const rows = ["<tr><th>station</th><th>OOTX id</th><th>fw</th><th>mode</th><th>hw</th>" +
                "<th>calibration</th><th>frames good</th><th>bad</th><th>from</th></tr>"];
  for (const k of ["0", "1"]) {
    const o = ootx[k] || {};
    const cal = o.calibrated == null ? "-" : o.calibrated ? '<span class="ok">on</span>' : '<span class="bad">off</span>';
    rows.push(`<tr class="station" data-station="${k}"><th>${"AB"[k]}</th><td class="ootxid">${hex(o.id)}</td>` +
      `<td>${o.fw_version == null ? "-" : "0x" + o.fw_version.toString(16)}</td><td>${o.mode ?? "-"}</td>` +
      `<td>${o.hw_version ?? "-"}</td><td>${cal}</td><td class="good">${o.good ?? "-"}</td>` +
      `<td class="badframes">${o.bad ?? (ootx.bad_total ?? "-")}</td><td>${esc(o.source || "")}</td></tr>`);
    if (o.cal) rows.push(`<tr><td></td><td colspan="8" style="text-align:left;font-size:11px">` +
      Object.entries(o.cal).map(([n, v]) => `${n} ${v.map(x => x.toFixed(4)).join(" / ")}`).join(", ") + "</td></tr>");
  }
  $("ootx").innerHTML = rows.join("");
}

function objectsTable(objs) {
  const rows = ["<tr><th>object</th><th>sensors</th><th>position [m]</th><th>method</th>" +
                "<th>error mm</th><th>error deg</th><th>latency ms</th></tr>"];
  for (const o of objs) {
    const p = dash.lastPose[o.id] || o.pose;
    rows.push(`<tr class="obj" data-id="${esc(o.id)}"><th>${esc(o.id)}</th><td>${o.sensors}</td>` +
      `<td class="pos">${p ? p.position.map(x => fmt(x, 3)).join(" ") : "no pose"}</td>` +
      `<td>${p ? esc(p.method) : "-"}</td><td class="err">${p ? fmt(p.error_mm, 2) : "-"}</td>` +
      `<td>${p ? fmt(p.error_deg, 2) : "-"}</td><td>${fmt(dash.latencyMs(), 1)}</td></tr>`);
  }
  $("objtable").innerHTML = rows.join("");
}

dash.latencyMs = () => dash.latency.length ? dash.latency.reduce((a, b) => a + b, 0) / dash.latency.length : null;

function ratesTable(rates) {
  const rows = ["<tr><th>object</th><th>sensor</th><th>updates/s</th><th>lost/s</th></tr>"];
  for (const [obj, list] of Object.entries(rates))
    for (const r of list)
      rows.push(`<tr class="rate"><th>${esc(obj)}</th><td>${r.sensor}</td><td class="hz">${r.hz}</td><td>${r.lost_per_s}</td></tr>`);
  $("ratetable").innerHTML = rows.join("");
}

function anglePlot(key, sensors) {
  const el = document.createElement("div");
  el.dataset.key = key;
  const box = $("angleplots");
  // plots in key order (object, then A0 A1 B0 B1), whatever order the sweeps arrived in
  const after = [...box.children].find(c => c.dataset.key > key);
  box.insertBefore(el, after || null);
  const series = [{}].concat(sensors.map(s => ({label: "s" + s, stroke: `hsl(${(s * 47) % 360},70%,45%)`,
                                              spanGaps: true, points: {show: false}})));
  const opts = {title: `${key} angle [rad]`, width: 520, height: 120, series,
                scales: {x: {time: false}}, legend: {show: false}};
  return {u: new uPlot(opts, [[]].concat(sensors.map(() => [])), el), sensors, el};
}

function onAngles(msg) {
  for (const [key, bySensor] of Object.entries(msg.series)) {
    const b = dash.buf[key] || (dash.buf[key] = {});
    for (const [s, pts] of Object.entries(bySensor)) (b[s] || (b[s] = [])).push(...pts);
    let tmax = -Infinity;
    for (const pts of Object.values(b)) if (pts.length) tmax = Math.max(tmax, pts[pts.length - 1][0]);
    for (const s of Object.keys(b)) b[s] = b[s].filter(p => p[0] > tmax - WINDOW_S && p[0] <= tmax);
    const sensors = Object.keys(b).map(Number).sort((x, y) => x - y);
    let p = dash.plots[key];
    if (!p || p.sensors.join() !== sensors.join()) {
      if (p) { p.u.destroy(); p.el.remove(); }
      p = dash.plots[key] = anglePlot(key, sensors);
    }
    // one x axis for all sensors: each series is null where that sensor has no sample
    const ts = [...new Set(sensors.flatMap(s => b[s].map(q => q[0])))].sort((x, y) => x - y);
    const at = new Map(ts.map((t, i) => [t, i]));
    const cols = sensors.map(s => { const c = new Array(ts.length).fill(null); b[s].forEach(q => { c[at.get(q[0])] = q[1]; }); return c; });
    p.u.setData([ts].concat(cols));
  }
}

function motorsPanel(m) {
  $("motorerr").innerHTML = m.error ? `<div class="bad">${esc(m.error)}</div>` : (m.busy ? esc(m.busy) + "..." : "");
  const cols = ["m", "bus.brd", "mode", "en", "setpoint", "position", "vel", "cur", "disp", "pwm", "absent", "bad", "plugs", "why", "lost"];
  $("motortable").innerHTML = "<tr>" + cols.map(c => `<th>${c}</th>`).join("") + "</tr>" +
    m.rows.map(r => "<tr class='motor'>" + cols.map(c => `<td>${esc(r[c])}</td>`).join("") + "</tr>").join("");
  if (!m.history.length) return;
  const t0 = m.history[0][0];
  const ts = m.history.map(h => h[0] - t0);
  const ids = Object.keys(m.history[m.history.length - 1][1]);
  const data = [ts];
  const series = [{}];
  ids.forEach(id => {
    data.push(m.history.map(h => (h[1][id] || [null, null])[0]));
    data.push(m.history.map(h => (h[1][id] || [null, null])[1]));
    series.push({label: `m${id} setpoint`, stroke: "#999", dash: [4, 4]}, {label: `m${id} position`, stroke: `hsl(${id * 120},70%,40%)`});
  });
  if (!dash.motorPlot || dash.motorPlot.series.length !== series.length) {
    if (dash.motorPlot) dash.motorPlot.destroy();
    dash.motorPlot = new uPlot({title: "position / setpoint (wall s)", width: 520, height: 170, series,
                                scales: {x: {time: false}}}, data, $("motorplot"));
  } else dash.motorPlot.setData(data);
}

function onStep(msg) {
  const data = [msg.samples.map(s => s[0]), msg.samples.map(s => s[1]), msg.samples.map(() => msg.target)];
  if (dash.stepPlot) dash.stepPlot.destroy();
  $("stepplot").innerHTML = "";
  dash.stepPlot = new uPlot({title: `step response, motor ${msg.motor} (ms)`, width: 520, height: 200,
    series: [{}, {label: "position", stroke: "#1565c0", width: 2}, {label: "target", stroke: "#c62828", dash: [5, 5]}],
    scales: {x: {time: false}}}, data, $("stepplot"));
  dash.step = msg;
}

function calibStation(s, ref) {
  // a calibration fit: angle error against the OOTX truth; a pose fit: error against ref
  if (s.table != null)
    return `<div class="calibstation" data-station="${s.station}"><b>station ${s.station}</b>: ` +
      `residual <span class="rms">${fmt(s.rms_urad, 1)}</span> urad over ${s.n} angles, angle error ` +
      `vs OOTX over +-60 x 45 deg <span class="angerr">${fmt(s.angle_error_urad, 1)}</span> urad ` +
      `(uncalibrated ${fmt(s.uncalibrated_urad, 0)} urad)<pre>${esc(s.table)}</pre></div>`;
  return `<div class="calibstation" data-station="${s.station}"><b>station ${s.station}</b>` +
    `${s.fixed ? " (gauge, fixed)" : ""}: position <span class="pos">${s.position.map(x => fmt(x, 4)).join(" ")}</span> m, ` +
    `q ${s.quaternion.map(x => fmt(x, 4)).join(" ")}, residual <span class="rms">${fmt(s.rms_urad, 1)}</span> urad` +
    (s.pos_err_mm == null ? "" : `; vs ${esc(ref)}: <span class="poserr">${fmt(s.pos_err_mm, 1)}</span> mm, ` +
      `<span class="roterr">${fmt(s.rot_err_deg, 3)}</span> deg`) + "</div>";
}

function onCalib(m) {
  dash.calib = m;
  dash.calibN = (dash.calibN || 0) + 1;
  const head = m.window ? `<div class="calibhead">${esc(m.title)}: ${m.n_samples} angles, t ` +
    `${fmt(m.window[0], 2)}..${fmt(m.window[1], 2)} s, objects ${esc((m.objects_used || []).join(", "))}` +
    (m.not_located && Object.keys(m.not_located).length ? `; not located: ${esc(JSON.stringify(m.not_located))}` : "") +
    `</div>` : `<div class="calibhead">${esc(m.title || "")}</div>`;
  const rel = m.relative ? `<div class="calibrel">B seen from A vs ${esc(m.reference)}: ` +
    `${fmt(m.relative.pos_mm, 1)} mm, ${fmt(m.relative.rot_deg, 3)} deg</div>` : "";
  const objs = (m.objects || []).map(o => `<div class="calibobj" data-id="${esc(o.id)}"><b>${esc(o.id)}</b>: ` +
    `<span class="ncal">${o.calibrated}</span>/${o.sensors} sensors calibrated, residual ` +
    `<span class="rms">${fmt(o.rms_urad, 1)}</span> urad, ${o.outliers} outlier angles; moved vs the config ` +
    `median <span class="moved">${fmt(o.moved_median_mm, 2)}</span> mm, max ${fmt(o.moved_max_mm, 2)} mm` +
    (o.truth ? ` (the config is the truth here)` : "") + "</div>").join("");
  $("calibresult").innerHTML = head + m.stations.map(s => calibStation(s, m.reference)).join("") + rel + objs;
}

function calibChoices(s) {
  const sel = $("calibname"), fits = Object.entries(s.calib_fits || {});
  if (sel.options.length !== fits.length)
    sel.innerHTML = fits.map(([k, v]) => `<option value="${k}">${esc(v)}</option>`).join("");
  const ob = $("calibobject"), ids = s.objects.map(o => o.id);
  if (ob.options.length !== ids.length + 1)
    ob.innerHTML = '<option value="">(object with most angles)</option>' +
      ids.map(i => `<option value="${esc(i)}">${esc(i)}</option>`).join("");
}

function onStatus(s) {
  dash.status = s;
  $("source").textContent = s.source;
  $("state").textContent = s.state + (s.source_error ? "" : "");
  if (s.source_error && s.source_error !== dash.lastSourceError) showError(s.source_error);
  dash.lastSourceError = s.source_error;
  ootxTable(s.ootx, s.ootx_bus);
  objectsTable(s.objects);
  ratesTable(s.rates);
  $("counters").textContent = JSON.stringify(Object.assign({}, s.counters, s.stats), null, 0);
  $("poserate").textContent = `poses ${fmt(s.pose_rate_hz, 1)}/s reaching the server, ` +
                              `${fmt(dash.pageRate(), 1)}/s reaching this page`;
  $("recording").textContent = s.recording ? "recording to " + s.recording : "";
  $("record").textContent = s.recording ? "stop recording" : "record";
  const sel = $("estimator");
  if (sel.options.length !== s.estimators.length)
    sel.innerHTML = s.estimators.map(e => `<option>${e}</option>`).join("");
  if (document.activeElement !== sel && s.estimator) sel.value = s.estimator;
  calibChoices(s);
  dash.scene = s.scene;
  if (window.View3D) View3D.update(dash.scene);   // the module (view3d.js) may load later
  if (s.motors) motorsPanel(s.motors);
  else $("motorerr").textContent = "no motor source (start with --console socket://127.0.0.1:PORT)";
}

dash.poseTimes = [];
dash.pageRate = () => { const now = Date.now(); dash.poseTimes = dash.poseTimes.filter(t => t > now - 2000); return dash.poseTimes.length / 2; };

function onPose(p) {
  dash.lastPose[p.object] = p;
  dash.poses += 1;
  dash.poseTimes.push(Date.now());
  // computed (server wall clock, same machine) -> shown here
  dash.latency.push(Date.now() - p.t_wall * 1000);
  if (dash.latency.length > 100) dash.latency.shift();
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => { $("conn").textContent = "live"; $("conn").className = "ok"; };
  ws.onclose = () => { $("conn").textContent = "offline (reconnecting)"; $("conn").className = "bad"; setTimeout(connect, 1000); };
  ws.onmessage = ev => {
    const m = JSON.parse(ev.data);
    if (m.type === "status") onStatus(m);
    else if (m.type === "angles") onAngles(m);
    else if (m.type === "pose") onPose(m);
    else if (m.type === "step") onStep(m);
    else if (m.type === "calib") onCalib(m);
    else if (m.type === "error") showError(m.text);
    else if (m.type === "info") $("info").textContent = m.text;
  };
}

$("config").addEventListener("change", async ev => {
  const f = ev.target.files[0];
  if (!f) return;
  const fd = new FormData(); fd.append("file", f, f.name);
  await post("/api/objects", fd, true);
  ev.target.value = "";
});
$("estimator").addEventListener("change", ev => post("/api/estimator", {name: ev.target.value}));
$("calibfit").addEventListener("click", () => post("/api/calibration", {
  fit: $("calibname").value || "board", window_s: +$("calibwindow").value, object: $("calibobject").value || null}));
$("record").addEventListener("click", () => post("/api/record", {}));
$("step").addEventListener("click", () => post("/api/step", {
  motor: +$("stepmotor").value, target: +$("steptarget").value,
  duration_ms: +$("stepms").value, every_ms: +$("stepevery").value}));
connect();
