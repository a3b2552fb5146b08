// 3D view on a 2D canvas: a perspective camera orbiting the scene (z up, metres).
// A 2D canvas instead of WebGL: a handful of points and lines need no GPU, and headless
// browsers draw it without a software GL stack.
"use strict";
const View3D = (() => {
  let yaw = -0.6, pitch = 0.45, dist = 7, drag = null, last = null;
  const STATION_COLOURS = ["#4fc3f7", "#ffb74d"];

  function basis() {
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    const fwd = [-cy * cp, -sy * cp, -sp];                // camera looks along fwd
    const right = [-sy, cy, 0];
    const up = [right[1] * fwd[2] - right[2] * fwd[1], right[2] * fwd[0] - right[0] * fwd[2],
                right[0] * fwd[1] - right[1] * fwd[0]];
    return {fwd, right, up};
  }

  function projector(canvas, centre) {
    const {fwd, right, up} = basis();
    const eye = centre.map((c, i) => c - fwd[i] * dist);
    const f = canvas.height * 1.2;
    return p => {
      const d = [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]];
      const z = d[0] * fwd[0] + d[1] * fwd[1] + d[2] * fwd[2];
      if (z < 0.05) return null;
      const x = d[0] * right[0] + d[1] * right[1] + d[2] * right[2];
      const y = d[0] * up[0] + d[1] * up[1] + d[2] * up[2];
      return [canvas.width / 2 + f * x / z, canvas.height / 2 - f * y / z];
    };
  }

  function line(ctx, P, a, b, colour, width) {
    const pa = P(a), pb = P(b);
    if (!pa || !pb) return;
    ctx.strokeStyle = colour; ctx.lineWidth = width || 1;
    ctx.beginPath(); ctx.moveTo(pa[0], pa[1]); ctx.lineTo(pb[0], pb[1]); ctx.stroke();
  }

  function dot(ctx, P, p, colour, r) {
    const q = P(p);
    if (!q) return;
    ctx.fillStyle = colour; ctx.beginPath(); ctx.arc(q[0], q[1], r, 0, 2 * Math.PI); ctx.fill();
  }

  function draw(canvas, scene) {
    const ctx = canvas.getContext("2d");
    ctx.fillStyle = "#10161f"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    const pts = scene.stations.map(s => s.t).concat(scene.objects.map(o => o.position));
    const centre = pts.length ? [0, 1, 2].map(i => pts.reduce((a, p) => a + p[i], 0) / pts.length)
                              : [0, 0, 0];
    const P = projector(canvas, centre);
    for (let k = -3; k <= 3; k++) {        // a 1 m grid on the floor
      line(ctx, P, [k, -3 + centre[1], 0], [k, 3 + centre[1], 0], "#2a3646");
      line(ctx, P, [-3, k + centre[1], 0], [3, k + centre[1], 0], "#2a3646");
    }
    scene.stations.forEach((s, i) => {
      const col = STATION_COLOURS[i % 2], R = s.R;
      const ax = [-R[0][2] * 0.4, -R[1][2] * 0.4, -R[2][2] * 0.4];   // optical axis: -Z
      line(ctx, P, s.t, [s.t[0] + ax[0], s.t[1] + ax[1], s.t[2] + ax[2]], col, 2);
      dot(ctx, P, s.t, col, 6);
      const q = P(s.t);
      if (q) { ctx.fillStyle = col; ctx.font = "12px sans-serif"; ctx.fillText(s.name, q[0] + 8, q[1] - 8); }
    });
    scene.objects.forEach(o => {
      scene.stations.forEach((s, k) => {
        const idx = k === 0 ? o.lit["0"] || o.lit[0] : o.lit["1"] || o.lit[1];
        (idx || []).forEach(i => line(ctx, P, s.t, o.sensors[i], STATION_COLOURS[k] + "55"));
      });
      for (let i = 1; i < o.trail.length; i++) line(ctx, P, o.trail[i - 1], o.trail[i], "#e0e0e0", 2);
      o.sensors.forEach(p => dot(ctx, P, p, "#81c784", 2.5));
      const q = P(o.position);
      if (q) { ctx.fillStyle = "#fff"; ctx.fillText(o.id, q[0] + 8, q[1] + 14); }
    });
  }

  function attach(canvas, redraw) {
    canvas.addEventListener("mousedown", e => { drag = [e.clientX, e.clientY]; last = [yaw, pitch]; });
    window.addEventListener("mouseup", () => { drag = null; });
    window.addEventListener("mousemove", e => {
      if (!drag) return;
      yaw = last[0] - (e.clientX - drag[0]) * 0.01;
      pitch = Math.max(-1.4, Math.min(1.4, last[1] + (e.clientY - drag[1]) * 0.01));
      redraw();
    });
    canvas.addEventListener("wheel", e => { dist = Math.max(1, dist * (e.deltaY > 0 ? 1.1 : 0.9)); redraw(); e.preventDefault(); });
  }

  return {draw, attach};
})();
