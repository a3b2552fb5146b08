// The 3D view on three.js (WebGL; bundled locally by scripts/setup.sh): stations with their
// optical axis and field of view, rays to the sensors they lit in the last moments, each
// object's sensors, pose axes and trail, a floor grid. z up and metres, as the tracker.
// Drawn only when a status message arrives or the camera moves: no animation loop.
import * as THREE from "three";
import {OrbitControls} from "/static/vendor/three/OrbitControls.js";

// Unlit colours, so the tests find them in the read-back pixels as they are written here.
const COLOURS = {background: "#10161f", grid: "#2a3646", gridCentre: "#3d4f66",
                 stations: ["#4fc3f7", "#ffb74d"], sensor: "#81c784", trail: "#e0e0e0"};
const FOV_H = 60, FOV_V = 45;            // lighthouse half-angles [deg], as the calibration panel
const FRUSTUM_M = 0.35;                  // how far the drawn field of view reaches [m]

function fail(panel, text) {
  const d = document.createElement("div");
  d.className = "view3d-error error";
  d.textContent = "3D view: " + text;
  panel.replaceChildren(d);
  window.View3D = {error: d.textContent, update() {}, colours: COLOURS};
}

function mix(a, b, f) { return new THREE.Color(a).lerp(new THREE.Color(b), f); }

function disposeAll(group) {
  group.traverse(o => { if (o.geometry) o.geometry.dispose(); });
  group.clear();
}

function segments(pairs, material) {
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.Float32BufferAttribute(pairs.flat(2), 3));
  return new THREE.LineSegments(g, material);
}

function stationGroup(s, mats) {
  const g = new THREE.Group();
  const R = s.R, t = s.t;
  // the station's frame: columns of R are its axes in the world; it looks along its -Z
  g.matrixAutoUpdate = false;
  g.matrix.set(R[0][0], R[0][1], R[0][2], t[0], R[1][0], R[1][1], R[1][2], t[1],
               R[2][0], R[2][1], R[2][2], t[2], 0, 0, 0, 1);
  g.add(new THREE.Mesh(new THREE.BoxGeometry(0.12, 0.12, 0.08), mats.body));
  const d = FRUSTUM_M, x = d * Math.tan(FOV_H * Math.PI / 180), y = d * Math.tan(FOV_V * Math.PI / 180);
  const c = [[x, y, -d], [-x, y, -d], [-x, -y, -d], [x, -y, -d]];
  const pairs = [[[0, 0, 0], [0, 0, -2 * d]]];            // optical axis
  c.forEach((p, i) => pairs.push([[0, 0, 0], p], [p, c[(i + 1) % 4]]));
  g.add(segments(pairs, mats.fov));
  return g;
}

function init() {
  const canvas = document.getElementById("scene3d");
  const panel = canvas.parentElement;
  let renderer;
  try {
    // preserveDrawingBuffer: the tests read the pixels back after the frame was shown
    renderer = new THREE.WebGLRenderer({canvas, antialias: true, preserveDrawingBuffer: true});
  } catch (e) {
    fail(panel, "WebGL is not available in this browser (" + (e.message || e) + ")");
    return;
  }
  renderer.setPixelRatio(1);
  renderer.setSize(canvas.width, canvas.height, false);
  renderer.setClearColor(COLOURS.background);
  canvas.addEventListener("webglcontextlost", ev => { ev.preventDefault(); fail(panel, "the WebGL context was lost"); });

  THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(50, canvas.width / canvas.height, 0.02, 100);
  camera.up.set(0, 0, 1);
  camera.position.set(5, -3, 3);
  const controls = new OrbitControls(camera, canvas);

  const grid = new THREE.GridHelper(6, 12, COLOURS.gridCentre, COLOURS.grid);
  grid.rotation.x = Math.PI / 2;           // GridHelper lies in x-z; the floor is x-y
  scene.add(grid);
  const fixed = new THREE.Group(), live = new THREE.Group();
  scene.add(fixed, live);

  const mats = COLOURS.stations.map(c => ({
    body: new THREE.MeshBasicMaterial({color: c}),
    fov: new THREE.LineBasicMaterial({color: mix(c, COLOURS.background, 0.35)}),
    // rays opaque but dimmed: the sensors drawn after them keep their own colour
    ray: new THREE.LineBasicMaterial({color: mix(c, COLOURS.background, 0.55)})}));
  const sensorMat = new THREE.PointsMaterial({color: COLOURS.sensor, size: 6, sizeAttenuation: false});
  const trailMat = new THREE.LineBasicMaterial({color: COLOURS.trail});
  const axesMat = new THREE.LineBasicMaterial({vertexColors: true});
  function poseAxes() {                    // the object's frame: x red, y green, z blue, 15 cm
    const a = segments([[[0, 0, 0], [0.15, 0, 0]], [[0, 0, 0], [0, 0.15, 0]], [[0, 0, 0], [0, 0, 0.15]]], axesMat);
    const rgb = [[1, 0.3, 0.3], [0.3, 1, 0.3], [0.4, 0.6, 1]];
    a.geometry.setAttribute("color", new THREE.Float32BufferAttribute(rgb.flatMap(c => [...c, ...c]), 3));
    return a;
  }

  const labels = document.createElement("div");
  labels.className = "view3d-labels";
  panel.style.position = "relative";
  panel.append(labels);
  let labelAt = [];                        // [element, world position]

  let stationKey = null, fitted = 0;

  function render() {
    renderer.render(scene, camera);
    const v = new THREE.Vector3();
    for (const [el, p] of labelAt) {
      v.set(p[0], p[1], p[2]).project(camera);
      el.style.display = v.z < 1 ? "" : "none";
      el.style.left = (canvas.offsetLeft + (v.x + 1) / 2 * canvas.clientWidth + 6) + "px";
      el.style.top = (canvas.offsetTop + (1 - v.y) / 2 * canvas.clientHeight - 16) + "px";
    }
  }

  function label(text, p, colour) {
    const el = document.createElement("span");
    el.textContent = text; el.style.color = colour;
    labels.append(el);
    labelAt.push([el, p]);
  }

  function fit(sc) {
    // aim at the middle of what is there, once per new set of things (orbiting is kept after)
    const pts = sc.stations.map(s => s.t).concat(sc.objects.map(o => o.position));
    const n = sc.stations.length * 10 + sc.objects.length;
    if (!pts.length || n === fitted) return;
    fitted = n;
    const c = [0, 1, 2].map(i => pts.reduce((a, p) => a + p[i], 0) / pts.length);
    const ext = Math.max(1, ...pts.map(p => Math.hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2])));
    const yaw = -1.9, pitch = 0.5, d = 2.4 * ext;   // from behind and above the stations
    controls.target.set(c[0], c[1], c[2]);
    camera.position.set(c[0] + d * Math.cos(yaw) * Math.cos(pitch),
                        c[1] + d * Math.sin(yaw) * Math.cos(pitch), c[2] + d * Math.sin(pitch));
    controls.update();
  }

  function update(sc) {
    if (!sc) return;
    const key = JSON.stringify(sc.stations);
    if (key !== stationKey) {              // stations move rarely (located, relocated)
      stationKey = key;
      disposeAll(fixed);
      sc.stations.forEach(s => fixed.add(stationGroup(s, mats[s.index % 2])));
    }
    disposeAll(live);
    labels.replaceChildren();
    labelAt = [];
    sc.stations.forEach(s => label(s.name, s.t, COLOURS.stations[s.index % 2]));
    for (const o of sc.objects) {
      for (const s of sc.stations) {
        const lit = o.lit[String(s.index)] || [];
        if (lit.length) live.add(segments(lit.map(i => [s.t, o.sensors[i]]), mats[s.index % 2].ray));
      }
      if (o.trail.length > 1) {
        const g = new THREE.BufferGeometry().setFromPoints(o.trail.map(p => new THREE.Vector3(...p)));
        live.add(new THREE.Line(g, trailMat));
      }
      const axes = poseAxes();
      axes.position.set(...o.position);
      if (o.quaternion) axes.quaternion.set(o.quaternion[1], o.quaternion[2], o.quaternion[3], o.quaternion[0]);
      live.add(axes);
      const pg = new THREE.BufferGeometry();
      pg.setAttribute("position", new THREE.Float32BufferAttribute(o.sensors.flat(), 3));
      const pts = new THREE.Points(pg, sensorMat);
      pts.renderOrder = 1;                 // over the rays that end on them
      live.add(pts);
      label(o.id, o.position, "#ffffff");
    }
    fit(sc);
    render();
  }

  controls.addEventListener("change", render);
  window.View3D = {update, error: null, colours: COLOURS};
  update(window.dash && window.dash.scene);
}

init();
