/* trirotor viewer: mounts every div.trirotor-viewer of the page from the JSON written beside it
   by trirotor.viz.viewer. Libraries: window.TrirotorVendor (three.js with OrbitControls, uPlot;
   vendor/build.sh). window.trirotorViewers lists the mounted viewers; each has a read-only
   state() (and window.trirotorViewer is the first), for tests and for people at the console. */
(function () {
  "use strict";
  const V = window.TrirotorVendor;
  const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2"];
  const SPEEDS = [0.1, 0.25, 0.5, 1, 2, 5, 10, 20];
  const SIZES = [1, 2, 5, 10, 20, 50, 100];
  const DASHES = [[], [8, 4], [2, 3], [10, 3, 2, 3], [4, 4], [1, 5]];
  const Z = new V.Vector3(0, 0, 1);

  function el(tag, attrs, parent, text) {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
    if (text !== undefined) node.textContent = text;
    if (parent) parent.appendChild(node);
    return node;
  }

  /** Index of the last sample with t[i] <= time (the first before it, the last after it). */
  function sampleAt(t, time) {
    let lo = 0, hi = t.length - 1;
    if (time <= t[0]) return 0;
    if (time >= t[hi]) return hi;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (t[mid] <= time) lo = mid; else hi = mid;
    }
    return lo;
  }

  /** One run: its vehicle (body, arms, rotor discs, blades, thrust arrows), trail and target. */
  class Run {
    constructor(data, color, scene) {
      this.d = data;
      this.color = color;
      const af = data.airframe;
      this.n = af.positions.length / 3;
      this.t = data.t;
      const arm = af.arm;
      this.arm = arm;
      this.hoverThrust = af.mass * af.gravity / this.n;
      this.vehicle = new V.Group();
      const body = new V.Mesh(new V.SphereGeometry(0.18 * arm, 16, 12),
        new V.MeshLambertMaterial({ color }));
      this.vehicle.add(body);
      const armMaterial = new V.MeshLambertMaterial({ color: 0x444444 });
      this.spinners = [];
      this.arrows = [];
      for (let k = 0; k < this.n; k++) {
        const p = new V.Vector3().fromArray(af.positions, 3 * k);
        const a = new V.Vector3().fromArray(af.axes, 3 * k).normalize();
        const bar = new V.Mesh(new V.CylinderGeometry(0.03 * arm, 0.03 * arm, p.length(), 8),
          armMaterial);
        bar.quaternion.setFromUnitVectors(new V.Vector3(0, 1, 0), p.clone().normalize());
        bar.position.copy(p).multiplyScalar(0.5);
        this.vehicle.add(bar);
        const hub = new V.Group();
        hub.position.copy(p);
        hub.quaternion.setFromUnitVectors(Z, a);
        hub.add(new V.Mesh(new V.CircleGeometry(0.35 * arm, 32), new V.MeshBasicMaterial({
          color, transparent: true, opacity: 0.3, side: V.DoubleSide, depthWrite: false,
        })));
        const spinner = new V.Group();
        spinner.add(new V.Mesh(new V.BoxGeometry(0.7 * arm, 0.07 * arm, 0.01 * arm),
          new V.MeshBasicMaterial({ color: 0x111111 })));
        hub.add(spinner);
        const arrow = new V.ArrowHelper(Z, new V.Vector3(), arm, 0xe08000);
        hub.add(arrow);
        this.vehicle.add(hub);
        this.spinners.push(spinner);
        this.arrows.push(arrow);
      }
      scene.add(this.vehicle);
      const trail = new V.BufferGeometry();
      trail.setAttribute("position", new V.Float32BufferAttribute(data.position, 3));
      this.trail = new V.Line(trail, new V.LineBasicMaterial({ color }));
      scene.add(this.trail);
      this.hasTarget = data.reference.length > 0;
      if (this.hasTarget) {
        this.addTargetPath(scene);
        this.target = new V.Mesh(new V.SphereGeometry(1, 12, 8),
          new V.MeshBasicMaterial({ color, transparent: true, opacity: 0.6 }));
        scene.add(this.target);
      }
    }

    /** The target's path, dashed, broken at each jump (no line across a target switch). */
    addTargetPath(scene) {
      const breaks = this.d.jumps.map((tj) => this.t.findIndex((s) => s >= tj));
      const bounds = [0, ...breaks, this.t.length];
      const material = new V.LineDashedMaterial({ color: this.color, dashSize: 0.2,
        gapSize: 0.15, transparent: true, opacity: 0.7 });
      for (let b = 0; b + 1 < bounds.length; b++) {
        const part = this.d.reference.slice(3 * bounds[b], 3 * bounds[b + 1]);
        if (part.length < 6) continue;
        const g = new V.BufferGeometry();
        g.setAttribute("position", new V.Float32BufferAttribute(part, 3));
        const line = new V.Line(g, material);
        line.computeLineDistances();
        scene.add(line);
      }
    }

    /** Interpolation weights at time: samples i, j and the fraction f between them. */
    weights(time) {
      const i = sampleAt(this.t, time);
      const j = Math.min(i + 1, this.t.length - 1);
      const f = j > i && time > this.t[i] ? Math.min(1, (time - this.t[i]) / (this.t[j] - this.t[i])) : 0;
      return { i, j, f };
    }

    value(name, width, k, w) {
      const a = this.d[name];
      return a[w.i * width + k] * (1 - w.f) + a[w.j * width + k] * w.f;
    }

    /** Pose, blades, arrows, trail and target at time; size magnifies the vehicle. */
    update(time, size) {
      const w = this.weights(time);
      this.now = w;
      this.vehicle.position.set(...[0, 1, 2].map((k) => this.value("position", 3, k, w)));
      const q = (i) => new V.Quaternion(this.d.quaternion[4 * i + 1], this.d.quaternion[4 * i + 2],
        this.d.quaternion[4 * i + 3], this.d.quaternion[4 * i]).normalize();
      this.vehicle.quaternion.slerpQuaternions(q(w.i), q(w.j), w.f);
      this.vehicle.scale.setScalar(size);
      this.spin = [];
      this.thrust = [];
      for (let k = 0; k < this.n; k++) {
        const angle = this.value("spin", this.n, k, w);
        this.spinners[k].rotation.z = angle;
        this.spin.push(angle);
        const F = this.value("thrust", this.n, k, w);
        this.thrust.push(F);
        const length = Math.max(1e-3, Math.abs(F) / this.hoverThrust) * this.arm;
        this.arrows[k].setDirection(F >= 0 ? Z : Z.clone().negate());
        this.arrows[k].setLength(length, 0.25 * this.arm, 0.12 * this.arm);
      }
      this.trail.geometry.setDrawRange(0, w.i + 1);
      if (this.hasTarget) {
        this.target.position.set(...[0, 1, 2].map((k) => this.value("reference", 3, k, w)));
        this.target.scale.setScalar(0.3 * this.arm * size);
      }
    }
  }

  /** Bounding box of every run's path and target: [centre Vector3, extent]. */
  function bounds(runs) {
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (const r of runs) {
      for (const a of [r.position, r.reference]) {
        for (let i = 0; i < a.length; i++) {
          lo[i % 3] = Math.min(lo[i % 3], a[i]);
          hi[i % 3] = Math.max(hi[i % 3], a[i]);
        }
      }
    }
    const centre = new V.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    const extent = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1);
    return { centre, extent, floor: lo[2] };
  }

  /** The union of the runs' sample times (the scrubber's steps) and each run's index map. */
  function timeGrid(runs) {
    const all = Array.from(new Set(runs.flatMap((r) => r.t))).sort((a, b) => a - b);
    const where = new Map(all.map((s, i) => [s, i]));
    return { times: all, index: runs.map((r) => r.t.map((s) => where.get(s))) };
  }

  function plotData(grid, runs, pick) {
    const series = [];
    runs.forEach((r, k) => {
      for (const values of pick(r)) {
        const y = new Array(grid.times.length).fill(null);
        grid.index[k].forEach((g, i) => { y[g] = values[i]; });
        series.push(y);
      }
    });
    return [grid.times, ...series];
  }

  function column(a, width, k) {
    return Array.from({ length: a.length / width }, (_, i) => a[i * width + k]);
  }

  function mount(root, data) {
    const runsData = data.runs;
    const grid = timeGrid(runsData);
    const times = grid.times;
    const bar = el("div", { class: "trv-bar" }, root);
    const play = el("button", { type: "button", class: "trv-play" }, bar, "play");
    const speed = el("select", { class: "trv-speed", title: "playback speed" }, bar);
    for (const s of SPEEDS) el("option", { value: String(s) }, speed, `${s}x`);
    speed.value = "1";
    const scrub = el("input", { type: "range", class: "trv-scrub", min: "0",
      max: String(times.length - 1), step: "1", value: "0", list: `${root.id}-jumps` }, bar);
    const label = el("span", { class: "trv-time" }, bar);
    const jumps = Array.from(new Set(runsData.flatMap((r) => r.jumps))).sort((a, b) => a - b);
    const ticks = el("datalist", { id: `${root.id}-jumps` }, bar);
    for (const tj of jumps) {
      const g = sampleAt(times, tj) + (times[sampleAt(times, tj)] < tj ? 1 : 0);
      el("option", { value: String(g) }, ticks);
      const b = el("button", { type: "button", class: "trv-jump" }, bar,
        `t = ${Number(times[g].toPrecision(6))} s: target switch`);
      b.addEventListener("click", () => seek(times[g]));
    }
    const follow = el("select", { class: "trv-follow", title: "camera" }, bar);
    el("option", { value: "-1" }, follow, "orbit camera");
    runsData.forEach((r, k) => el("option", { value: String(k) }, follow, `follow ${r.name}`));
    const sizeSel = el("select", { class: "trv-size", title: "vehicle size" }, bar);
    for (const s of SIZES) el("option", { value: String(s) }, sizeSel, `vehicle x${s}`);
    const box = bounds(runsData);
    const arm = Math.max(...runsData.map((r) => r.airframe.arm));
    // by default the vehicle is magnified to about 1/15 of the scene
    sizeSel.value = String(SIZES.filter((s) => s <= Math.max(1, box.extent / (15 * arm))).pop());

    const sceneBox = el("div", { class: "trv-scene" }, root);
    const legend = el("div", { class: "trv-legend" }, root);
    runsData.forEach((r, k) => {
      const item = el("span", {}, legend);
      el("span", { class: "trv-swatch", style: `background:${COLORS[k % COLORS.length]}` }, item);
      el("span", {}, item, `${r.name} (${r.airframe.name})`);
      if (r.status !== "completed") el("span", { class: "trv-stopped" }, item, `: ${r.message}`);
    });

    let renderer = null, frames = 0, pending = false;
    const scene = new V.Scene();
    scene.background = new V.Color(0xfafafa);
    scene.add(new V.AmbientLight(0xffffff, 0.7));
    const sun = new V.DirectionalLight(0xffffff, 1.5);
    sun.position.set(1, -1, 2);
    scene.add(sun);
    const gridHelper = new V.GridHelper(Math.ceil(box.extent * 1.5), 20, 0xbbbbbb, 0xdddddd);
    gridHelper.rotation.x = Math.PI / 2;
    gridHelper.position.set(box.centre.x, box.centre.y, box.floor);
    scene.add(gridHelper);
    const runs = runsData.map((r, k) => new Run(r, COLORS[k % COLORS.length], scene));
    const width = () => Math.max(320, sceneBox.clientWidth);
    const camera = new V.PerspectiveCamera(45, width() / 480, box.extent / 1e4, box.extent * 100);
    camera.up.set(0, 0, 1);
    camera.position.copy(box.centre).add(new V.Vector3(0.9, -1.3, 0.8).multiplyScalar(box.extent));
    let controls = null;
    try {
      renderer = new V.WebGLRenderer({ antialias: true });
      renderer.setPixelRatio(window.devicePixelRatio || 1);
      renderer.setSize(width(), 480);
      sceneBox.appendChild(renderer.domElement);
      controls = new V.OrbitControls(camera, renderer.domElement);
      controls.target.copy(box.centre);
      controls.update();
      controls.addEventListener("change", requestRender);
    } catch (err) {
      renderer = null;
      el("div", { class: "trv-nogl" }, sceneBox, `3D view unavailable (WebGL): ${err.message}`);
    }

    const plotsBox = el("div", { class: "trv-plots" }, root);
    const plotWidth = () => Math.max(340, Math.floor(plotsBox.clientWidth / 3) - 10);
    const runSeries = (title, unit, perRotor) => {
      const s = [{ label: "t (s)" }];
      runs.forEach((r, k) => {
        const n = perRotor ? r.n : 1;
        for (let i = 0; i < n; i++) {
          s.push({ label: perRotor ? `${r.d.name} rotor ${i + 1}` : r.d.name,
            stroke: r.color, width: 1.5, dash: DASHES[i % DASHES.length], spanGaps: true });
        }
      });
      return { title, series: s, axes: [{ label: "t (s)" }, { label: unit, size: 60 }] };
    };
    const noMouse = () => null; // the cursor follows the scrubber, not the mouse
    // uPlot swallows a click on the plot after a cursor move it takes for a drag; none here
    const keepClick = () => {};
    const plotSpecs = [
      [runSeries("position error |p - r|", "m", false),
        (r) => [r.error.length ? r.error : r.t.map(() => null)]],
      [runSeries("tilt of the thrust axis from vertical", "deg", false), (r) => [r.tilt]],
      [runSeries("rotor speeds", "rad/s", true),
        (r) => Array.from({ length: r.airframe.positions.length / 3 },
          (_, k) => column(r.rotor_speed, r.airframe.positions.length / 3, k))],
    ];
    const plots = plotSpecs.map(([opts, pick]) => {
      const u = new V.uPlot({
        ...opts, width: plotWidth(), height: 240, scales: { x: { time: false } },
        cursor: { y: false, drag: { x: false, y: false, setScale: false, click: keepClick },
          points: { show: false },
          bind: { mousedown: noMouse, mouseup: noMouse, dblclick: noMouse, mousemove: noMouse,
            mouseleave: noMouse, mouseenter: noMouse } },
      }, plotData(grid, runsData, pick), el("div", { class: "trv-plot" }, plotsBox));
      u.over.addEventListener("click", (e) =>
        seek(u.posToVal(e.clientX - u.over.getBoundingClientRect().left, "x")));
      return u;
    });

    let time = times[0], playing = false, last = null;

    function requestRender() {
      if (!renderer || pending) return;
      pending = true;
      requestAnimationFrame(() => {
        pending = false;
        renderer.render(scene, camera);
        frames += 1;
      });
    }

    function followed() {
      const k = Number(follow.value);
      return k >= 0 ? runs[k] : null;
    }

    function update() {
      const size = Number(sizeSel.value);
      for (const r of runs) r.update(time, size);
      const g = sampleAt(times, time);
      scrub.value = String(g);
      label.textContent = `t = ${time.toFixed(2)} s`;
      const r = followed();
      if (r && controls) {
        const shift = r.vehicle.position.clone().sub(controls.target);
        camera.position.add(shift);
        controls.target.copy(r.vehicle.position);
        controls.update();
      }
      for (const u of plots) u.setCursor({ left: u.valToPos(time, "x"), top: u.over.clientHeight / 2 });
      requestRender();
    }

    function seek(t) {
      time = Math.min(times[times.length - 1], Math.max(times[0], t));
      update();
    }

    function tick(now) {
      if (!playing) return;
      if (last !== null) time += ((now - last) / 1000) * Number(speed.value);
      last = now;
      if (time >= times[times.length - 1]) {
        time = times[times.length - 1];
        setPlaying(false);
      }
      update();
      if (playing) requestAnimationFrame(tick);
    }

    function setPlaying(on) {
      playing = on;
      play.textContent = on ? "pause" : "play";
      last = null;
      if (on) {
        if (time >= times[times.length - 1]) time = times[0];
        requestAnimationFrame(tick);
      }
    }

    play.addEventListener("click", () => setPlaying(!playing));
    scrub.addEventListener("input", () => { setPlaying(false); seek(times[Number(scrub.value)]); });
    sizeSel.addEventListener("change", update);
    follow.addEventListener("change", () => {
      const r = followed();
      if (r && controls) {
        const away = camera.position.clone().sub(controls.target).normalize();
        controls.target.copy(r.vehicle.position);
        camera.position.copy(r.vehicle.position)
          .add(away.multiplyScalar(12 * r.arm * Number(sizeSel.value)));
        controls.update();
      }
      update();
    });
    window.addEventListener("resize", () => {
      if (renderer) {
        camera.aspect = width() / 480;
        camera.updateProjectionMatrix();
        renderer.setSize(width(), 480);
      }
      for (const u of plots) u.setSize({ width: plotWidth(), height: 240 });
      update();
    });
    update();
    queueMicrotask(update); // after uPlot's first layout (also a microtask): place the cursors

    const viewer = {
      id: root.id,
      state() {
        return {
          t: time,
          index: Number(scrub.value),
          times: times.length,
          jumps: jumps.slice(),
          playing,
          speed: Number(speed.value),
          follow: Number(follow.value),
          size: Number(sizeSel.value),
          webgl: renderer !== null,
          frames,
          camera: camera.position.toArray(),
          cursors: plots.map((u) => u.cursor.left),
          runs: runs.map((r) => ({
            name: r.d.name,
            position: r.vehicle.position.toArray(),
            quaternion: r.vehicle.quaternion.toArray(),
            spin: r.spin.slice(),
            thrust: r.thrust.slice(),
            target: r.hasTarget ? r.target.position.toArray() : null,
          })),
        };
      },
    };
    window.trirotorViewers.push(viewer);
    if (!window.trirotorViewer) window.trirotorViewer = viewer;
  }

  window.trirotorViewers = window.trirotorViewers || [];
  function boot() {
    for (const data of document.querySelectorAll("script[data-viewer]")) {
      const root = document.getElementById(data.getAttribute("data-viewer"));
      if (root && !root.hasChildNodes()) mount(root, JSON.parse(data.textContent));
    }
  }
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", boot);
  else boot();
})();
