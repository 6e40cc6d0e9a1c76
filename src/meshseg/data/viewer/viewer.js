/* meshseg viewer: shows a segmentation written by meshseg.html_viewer.
 *
 * The page carries its data in script elements: "meshseg-meta" (JSON) and
 * one "meshseg-NAME" element per typed array (zlib-deflated, base64). It
 * loads nothing from the network. Every text from the input is put on
 * screen with textContent, never parsed as markup.
 *
 * Scripting hook, once the page has loaded (window.meshsegViewer.ready is
 * true):
 *   meshsegViewer.stages            stage names the page has ("input",
 *                                   "triangle_merging", "region_merging",
 *                                   "boundary_trimming")
 *   meshsegViewer.setStage(name)    show a stage ("input": the triangles
 *                                   coloured by normal, each its own region)
 *   meshsegViewer.setRegionAngle(d) show stage 2 replayed at d degrees
 *                                   (0..180); returns the region count
 *   meshsegViewer.regionCount()     regions of the stage shown
 *   meshsegViewer.regionAt(x, y)    region id under canvas pixel (x, y)
 *                                   (CSS pixels from the canvas' top left),
 *                                   or -1 (background); on "input", the
 *                                   triangle id
 *   meshsegViewer.faceAt(x, y)      the triangle under that pixel, or -1
 *   meshsegViewer.ray(x, y)         {origin, direction} of the ray through
 *                                   the pixel's centre that regionAt casts
 *   meshsegViewer.project([x,y,z])  canvas pixel of a point of the mesh
 *   meshsegViewer.regionColors()    the shown stage's colours, [[r,g,b],...]
 *   meshsegViewer.setView(dir)      look at the mesh from direction dir
 *   meshsegViewer.surfaceOf(r)      the surface text the region information
 *                                   shows for region r (its kind and sizes),
 *                                   or null (no surfaces, or another stage)
 *   meshsegViewer.drawn()           a promise resolved once the page has
 *                                   drawn its latest change (it draws
 *                                   once per animation frame)
 */
(function () {
  "use strict";
  const T = MESHSEG_THREE;
  T.ColorManagement.enabled = false; // region colours go to the screen as given
  const meta = JSON.parse(document.getElementById("meshseg-meta").textContent);
  const STAGE_TITLE = {
    input: "input normals",
    triangle_merging: "stage 1: triangle merging",
    region_merging: "stage 2: region merging",
    boundary_trimming: "stage 3: boundary trimming",
    surface_merging: "stage 4: surface merging",
  };
  const BACKGROUND = 0xf4f4f4;

  function el(tag, parent, text, cls) {
    const e = document.createElement(tag);
    if (text !== undefined && text !== null) e.textContent = String(text);
    if (cls) e.className = cls;
    if (parent) parent.appendChild(e);
    return e;
  }

  function showError(err) {
    console.error(err);
    el("div", document.body, "meshseg viewer: " + (err && err.message ? err.message : err), "ms-error");
  }

  // ---------------------------------------------------------------- data

  function base64Bytes(text) {
    if (typeof Uint8Array.fromBase64 === "function") return Uint8Array.fromBase64(text);
    const s = atob(text);
    const out = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }

  const TYPES = {
    float32: Float32Array, float64: Float64Array, int32: Int32Array,
    uint16: Uint16Array, uint32: Uint32Array, uint8: Uint8Array,
  };

  async function loadArray(name) {
    const info = meta.arrays[name];
    const node = document.getElementById("meshseg-" + name);
    const packed = base64Bytes(node.textContent.trim());
    node.textContent = ""; // free the text
    const stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("deflate"));
    const buf = await new Response(stream).arrayBuffer();
    const Type = TYPES[info.dtype];
    if (buf.byteLength !== info.length * Type.BYTES_PER_ELEMENT) {
      throw new Error("array " + name + " has " + buf.byteLength + " bytes, expected " +
        info.length * Type.BYTES_PER_ELEMENT);
    }
    return new Type(buf);
  }

  // ------------------------------------------------------- region colours
  // A port of meshseg.export.region_colors (same arithmetic, same order), so
  // that stage 2 replayed at any angle is coloured as STEM.stage2.ply would be.

  const GOLDEN = 0.6180339887498949;
  const LEVELS = [[0.70, 0.95], [0.95, 0.75], [0.45, 0.90]];
  const MIN_DISTANCE = 60.0;
  const MAX_TRIES = 64;

  function roundHalfEven(x) {
    const f = Math.floor(x);
    const d = x - f;
    if (d < 0.5) return f;
    if (d > 0.5) return f + 1;
    return f % 2 === 0 ? f : f + 1;
  }

  function candidate(id, tries, out, o) {
    const hue = (id * GOLDEN + tries * 0.1381966) % 1.0;
    const lv = LEVELS[(id + tries) % 3];
    const sat = lv[0], val = lv[1];
    const h6 = hue * 6.0;
    const sector = Math.floor(h6) % 6;
    const frac = h6 - Math.floor(h6);
    const p = val * (1.0 - sat);
    const q = val * (1.0 - sat * frac);
    const t = val * (1.0 - sat * (1.0 - frac));
    const rgb = [[val, t, p], [q, val, p], [p, val, t], [p, q, val], [t, p, val], [val, p, q]][sector];
    for (let c = 0; c < 3; c++) out[o + c] = roundHalfEven(rgb[c] * 255.0);
  }

  function regionColors(k, pairs) {
    const rgb = new Float64Array(3 * k);
    for (let r = 0; r < k; r++) candidate(r, 0, rgb, 3 * r);
    const np = pairs.length / 2;
    const adj = new Map();
    const steps = new Set();
    for (let i = 0; i < np; i++) {
      const a = pairs[2 * i], b = pairs[2 * i + 1];
      if (a === b) continue;
      if (!adj.has(a)) adj.set(a, []);
      if (!adj.has(b)) adj.set(b, []);
      adj.get(a).push(b);
      adj.get(b).push(a);
      if (dist(rgb, 3 * a, rgb, 3 * b) < MIN_DISTANCE) steps.add(Math.max(a, b));
    }
    const order = Array.from(steps).sort((x, y) => x - y);
    for (const r of order) {
      const nb = adj.get(r);
      let pick = -1, best = -1, bestDist = -Infinity;
      const cands = new Float64Array(3 * MAX_TRIES);
      for (let t = 0; t < MAX_TRIES; t++) {
        candidate(r, t, cands, 3 * t);
        let d = Infinity;
        for (const n of nb) d = Math.min(d, dist(cands, 3 * t, rgb, 3 * n));
        if (d >= MIN_DISTANCE) { pick = t; break; }
        if (d > bestDist) { bestDist = d; best = t; }
      }
      if (pick < 0) pick = best;
      for (let c = 0; c < 3; c++) rgb[3 * r + c] = cands[3 * pick + c];
    }
    const out = new Uint8Array(3 * k);
    for (let i = 0; i < 3 * k; i++) out[i] = rgb[i];
    return out;
  }

  function dist(x, i, y, j) {
    const a = x[i] - y[j], b = x[i + 1] - y[j + 1], c = x[i + 2] - y[j + 2];
    return Math.sqrt(a * a + b * b + c * c);
  }

  // --------------------------------------------------------- the viewer

  async function start() {
    const names = Object.keys(meta.arrays);
    const loaded = await Promise.all(names.map(loadArray));
    const A = {};
    names.forEach((n, i) => { A[n] = loaded[i]; });
    const m = meta.n_faces;
    const nv = meta.n_vertices;
    const P = A.positions;
    const idx = new Int32Array(3 * m);
    { // meshseg.html_viewer.encode_triangles: LEB128 numbers, 0 = next new vertex
      const c = A.index_codes;
      let o = 0, next = 0;
      for (let i = 0; i < 3 * m; i++) {
        let code = 0, shift = 0, b;
        do { b = c[o++]; code += (b & 127) * 2 ** shift; shift += 7; } while (b & 128);
        const id = code === 0 ? next++ : next - code;
        if (!(id >= 0 && id < nv) || o > c.length) throw new Error("corrupt triangle data");
        idx[i] = id;
      }
    }

    // ------------------------------------------------ stage states
    const stageNames = ["input"].concat(meta.stages.map((s) => s.name));
    // the fitted surface of every final region (meta.surfaces, when written)
    const surf = meta.surfaces || null;
    function surfaceText(r) {
      if (!surf || stage !== surf.stage || !(r >= 0 && r < surf.kinds.length)) return null;
      const kind = String(surf.kinds[r]);
      const p = surf.parameters[r] || {};
      const fmt = (x) => (typeof x === "number" ? x.toPrecision(5) : "-");
      const bits = [];
      for (const key of ["radius", "major_radius", "minor_radius", "half_angle_deg"]) {
        if (key in p) bits.push(key.replace(/_/g, " ") + " " + fmt(p[key]));
      }
      return bits.length ? kind + " (" + bits.join(", ") + ")" : kind;
    }
    const hasMerges = "merges" in A;
    const base = A.labels_triangle_merging;
    const k1 = meta.stages[0].regions;
    const fixed = {}; // stage -> {labels, count, pairs, colors}
    for (const s of meta.stages) {
      if (s.name === "region_merging") continue;
      const pairs = A["pairs_" + s.name];
      fixed[s.name] = { labels: A["labels_" + s.name], count: s.regions, pairs, colors: regionColors(s.regions, pairs) };
    }
    const replayCache = new Map();

    function replay(angle) {
      // RegionHierarchy.n_merges_at: the merges before the first dot < cos(angle)
      const cosT = Math.cos(angle * (Math.PI / 180));
      const dots = A.merge_dots, merges = A.merges;
      let n = dots.length;
      for (let i = 0; i < dots.length; i++) if (dots[i] < cosT) { n = i; break; }
      if (replayCache.has(n)) return replayCache.get(n);
      // RegionHierarchy.labels_at: union-find whose roots are the groups'
      // smallest ids, numbered in increasing order (first appearance)
      const parent = new Int32Array(k1);
      for (let r = 0; r < k1; r++) parent[r] = r;
      for (let i = 0; i < n; i++) parent[merges[2 * i + 1]] = merges[2 * i];
      for (let r = 0; r < k1; r++) parent[r] = parent[parent[r]];
      const map = new Int32Array(k1);
      let count = 0;
      for (let r = 0; r < k1; r++) if (parent[r] === r) map[r] = count++;
      for (let r = 0; r < k1; r++) map[r] = map[parent[r]];
      const labels = new Int32Array(m);
      for (let f = 0; f < m; f++) labels[f] = map[base[f]];
      const p1 = A.pairs_triangle_merging;
      const seen = new Set();
      const pairList = [];
      for (let i = 0; i < p1.length; i += 2) {
        let a = map[p1[i]], b = map[p1[i + 1]];
        if (a === b) continue;
        if (a > b) { const t = a; a = b; b = t; }
        const key = a * count + b;
        if (seen.has(key)) continue;
        seen.add(key);
        pairList.push(a, b);
      }
      const pairs = Int32Array.from(pairList);
      const state = { labels, count, pairs, colors: regionColors(count, pairs), n };
      if (replayCache.size > 8) replayCache.delete(replayCache.keys().next().value);
      replayCache.set(n, state);
      return state;
    }

    // ------------------------------------------------ geometry
    const pos9 = new Float32Array(9 * m);
    for (let i = 0; i < 3 * m; i++) {
      const v = idx[i];
      pos9[3 * i] = P[3 * v]; pos9[3 * i + 1] = P[3 * v + 1]; pos9[3 * i + 2] = P[3 * v + 2];
    }
    const cross = new Float64Array(3 * m); // twice the area times the unit normal
    for (let f = 0; f < m; f++) {
      const o = 9 * f;
      const ux = pos9[o + 3] - pos9[o], uy = pos9[o + 4] - pos9[o + 1], uz = pos9[o + 5] - pos9[o + 2];
      const wx = pos9[o + 6] - pos9[o], wy = pos9[o + 7] - pos9[o + 1], wz = pos9[o + 8] - pos9[o + 2];
      cross[3 * f] = uy * wz - uz * wy; cross[3 * f + 1] = uz * wx - ux * wz; cross[3 * f + 2] = ux * wy - uy * wx;
    }
    const inputColors = new Uint8Array(3 * m);
    for (let f = 0; f < m; f++) {
      const x = cross[3 * f], y = cross[3 * f + 1], z = cross[3 * f + 2];
      const len = Math.hypot(x, y, z) || 1;
      inputColors[3 * f] = Math.round(127.5 + 127.5 * x / len);
      inputColors[3 * f + 1] = Math.round(127.5 + 127.5 * y / len);
      inputColors[3 * f + 2] = Math.round(127.5 + 127.5 * z / len);
    }
    const geom = new T.BufferGeometry();
    geom.setAttribute("position", new T.BufferAttribute(pos9, 3));
    const col9 = new Uint8Array(9 * m);
    const colorAttr = new T.BufferAttribute(col9, 3, true);
    geom.setAttribute("color", colorAttr);
    geom.computeBoundingSphere();
    const scene = new T.Scene();
    scene.background = new T.Color(BACKGROUND);
    const material = new T.MeshLambertMaterial({
      vertexColors: true, flatShading: true, side: T.DoubleSide,
      polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1,
    });
    const mesh = new T.Mesh(geom, material);
    scene.add(mesh);
    const wire = new T.Mesh(geom, new T.MeshBasicMaterial({ color: 0x333333, wireframe: true }));
    wire.visible = false;
    scene.add(wire);
    const segPos = new Float32Array(A.boundary_segments.length * 3);
    A.boundary_segments.forEach((v, i) => { segPos.set(P.subarray(3 * v, 3 * v + 3), 3 * i); });
    const lineGeom = new T.BufferGeometry();
    lineGeom.setAttribute("position", new T.BufferAttribute(segPos, 3));
    const lines = new T.LineSegments(lineGeom, new T.LineBasicMaterial({ color: 0x111111 }));
    scene.add(lines);
    function pointCloud(ids, color, size) {
      const pp = new Float32Array(ids.length * 3);
      ids.forEach((v, i) => { pp.set(P.subarray(3 * v, 3 * v + 3), 3 * i); });
      const g = new T.BufferGeometry();
      g.setAttribute("position", new T.BufferAttribute(pp, 3));
      return new T.Points(g, new T.PointsMaterial({ color, size, sizeAttenuation: false }));
    }
    const segPoints = pointCloud(A.segment_vertices, 0x1040c0, 4);
    const junctions = pointCloud(A.junctions, 0xd01010, 5);
    segPoints.visible = false;
    scene.add(segPoints, junctions);

    // ------------------------------------------------ page
    const header = el("header", document.body, null, "ms-header");
    el("h1", header, "meshseg" + (meta.title ? ": " + meta.title : ""));
    el("div", header, meta.n_faces.toLocaleString("en") + " triangles, " +
      meta.n_vertices.toLocaleString("en") + " vertices; meshseg " + meta.version, "ms-sub");
    el("div", header, Object.entries(meta.parameters).map(([k, v]) => k + "=" + JSON.stringify(v)).join("  "), "ms-params");
    const table = el("table", header, null, "ms-stages");
    const tr = el("tr", table);
    ["stage", "regions", "seconds"].forEach((h) => el("th", tr, h));
    for (const s of meta.stages) {
      const row = el("tr", table);
      el("td", row, STAGE_TITLE[s.name]);
      el("td", row, s.regions.toLocaleString("en"));
      el("td", row, s.seconds === null ? "-" : s.seconds.toFixed(3));
    }
    // a side bar for the controls and details, so that nothing covers the
    // canvas: every canvas pixel is the mesh or the background
    const body = el("div", document.body, null, "ms-body");
    const side = el("div", body, null, "ms-side");
    const main = el("div", body, null, "ms-main");
    const renderer = new T.WebGLRenderer({ antialias: m <= 2000000, preserveDrawingBuffer: true });
    renderer.outputColorSpace = T.LinearSRGBColorSpace;
    renderer.toneMapping = T.NoToneMapping;
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    main.appendChild(renderer.domElement);
    const canvas = renderer.domElement;
    canvas.className = "ms-canvas";

    const panel = el("div", side, null, "ms-panel");
    const stageSel = el("select", el("label", panel, "stage "));
    for (const s of stageNames) {
      const o = el("option", stageSel, STAGE_TITLE[s]);
      o.value = s;
    }
    const sliderLabel = el("label", panel, "region angle ");
    const slider = el("input", sliderLabel);
    slider.type = "range"; slider.min = "0"; slider.max = "180"; slider.step = "0.5";
    const angleOut = el("span", sliderLabel, "", "ms-angle");
    if (!hasMerges) { slider.disabled = true; sliderLabel.title = "stage 2 did not run"; }
    const countOut = el("div", panel, "", "ms-count");
    function toggle(text, obj, on) {
      const lab = el("label", panel, null, "ms-toggle");
      const box = el("input", lab);
      box.type = "checkbox"; box.checked = on;
      el("span", lab, " " + text);
      box.addEventListener("change", () => { obj.visible = box.checked; render(); });
      return box;
    }
    toggle("boundary lines", lines, true);
    toggle("segment-vertices", segPoints, false);
    toggle("junctions", junctions, true);
    toggle("wireframe", wire, false);
    const resetBtn = el("button", panel, "reset view");
    const info = el("div", side, "hover or click a region", "ms-info");

    // ------------------------------------------------ camera
    const sphere = geom.boundingSphere;
    const camera = new T.PerspectiveCamera(30, 1, sphere.radius / 100, sphere.radius * 100);
    const headlight = new T.DirectionalLight(0xffffff, 2.2);
    headlight.position.set(0.3, 0.5, 1);
    camera.add(headlight);
    scene.add(camera);
    scene.add(new T.AmbientLight(0xffffff, 0.9));
    const controls = new T.OrbitControls(camera, canvas);
    controls.target.copy(sphere.center);
    function setView(dir) {
      const d = new T.Vector3(dir[0], dir[1], dir[2]).normalize();
      camera.up.set(0, 0, 1);
      if (Math.abs(d.z) > 0.999) camera.up.set(0, 1, 0);
      const dist = sphere.radius / Math.sin((camera.fov / 2) * Math.PI / 180) * 1.05;
      camera.position.copy(sphere.center).addScaledVector(d, dist);
      controls.target.copy(sphere.center);
      camera.lookAt(sphere.center);
      controls.update();
      render();
    }
    resetBtn.addEventListener("click", () => setView([1, 1, 1]));
    function resize() {
      const w = Math.max(1, main.clientWidth), h = Math.max(1, main.clientHeight);
      renderer.setSize(w, h, true);
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
      render();
    }
    let frame = 0;
    let waiting = [];
    function render() { // one draw per animation frame, however many changes
      if (!frame) {
        frame = requestAnimationFrame(() => {
          frame = 0;
          renderer.render(scene, camera);
          const done = waiting;
          waiting = [];
          done.forEach((resolve) => resolve(true));
        });
      }
    }
    function drawn() { // a promise of the next draw
      return new Promise((resolve) => { waiting.push(resolve); render(); });
    }
    controls.addEventListener("change", render);
    window.addEventListener("resize", resize);

    // ------------------------------------------------ state
    let stage = meta.final_stage;
    let angle = meta.region_angle === null ? 0 : meta.region_angle;
    let current = null;
    let pinned = -1;
    function applyColors(colors, labels) {
      for (let f = 0; f < m; f++) {
        const o = labels ? 3 * labels[f] : 3 * f;
        const r = colors[o], g = colors[o + 1], b = colors[o + 2];
        const q = 9 * f;
        col9[q] = r; col9[q + 1] = g; col9[q + 2] = b;
        col9[q + 3] = r; col9[q + 4] = g; col9[q + 5] = b;
        col9[q + 6] = r; col9[q + 7] = g; col9[q + 8] = b;
      }
      colorAttr.needsUpdate = true;
    }
    function update() {
      if (stage === "input") {
        current = null;
        applyColors(inputColors, null);
      } else if (stage === "region_merging") {
        current = replay(angle);
        applyColors(current.colors, current.labels);
      } else {
        current = fixed[stage];
        applyColors(current.colors, current.labels);
      }
      pinned = -1; // the details of a region of another labelling are gone
      showInfo(-1, false);
      stageSel.value = stage;
      slider.value = String(angle);
      angleOut.textContent = hasMerges ? angle.toFixed(1) + "\u00b0" : "-";
      countOut.textContent = regionCount().toLocaleString("en") +
        (stage === "input" ? " triangles" : " regions");
      render();
    }
    function regionCount() { return current ? current.count : m; }
    function setStage(name) {
      if (!stageNames.includes(name)) throw new Error("unknown stage " + String(name) + "; one of " + stageNames.join(", "));
      stage = name;
      update();
      return regionCount();
    }
    function setRegionAngle(deg) {
      const a = Number(deg);
      if (!hasMerges) throw new Error("stage 2 did not run: no merges to replay");
      if (!(a >= 0 && a <= 180)) throw new Error("region angle must be in [0, 180], got " + String(deg));
      angle = a;
      stage = "region_merging";
      update();
      return regionCount();
    }
    stageSel.addEventListener("change", () => setStage(stageSel.value));
    slider.addEventListener("input", () => setRegionAngle(Number(slider.value)));

    // The triangle under a pixel: the nearest one the ray through the
    // pixel's centre hits (Moller-Trumbore, both sides), on the CPU.
    const ray = new T.Vector3();
    // the page's positions are the mesh's times 2**-position_exponent (exact):
    // ray() and project() speak the mesh's own units
    const unit = Math.pow(2, meta.position_exponent || 0);
    function rayAt(x, y) { // from the eye through the centre of pixel (x, y)
      const w = canvas.clientWidth, h = canvas.clientHeight;
      const px = Math.floor(x) + 0.5, py = Math.floor(y) + 0.5;
      ray.set(px / w * 2 - 1, 1 - py / h * 2, 0.5).unproject(camera).sub(camera.position).normalize();
      return { origin: camera.position.toArray().map((c) => c * unit), direction: ray.toArray() };
    }
    function faceAt(x, y) {
      const w = canvas.clientWidth, h = canvas.clientHeight;
      if (!(x >= 0 && y >= 0 && x < w && y < h)) return -1;
      rayAt(x, y);
      const ox = camera.position.x, oy = camera.position.y, oz = camera.position.z;
      const dx = ray.x, dy = ray.y, dz = ray.z;
      let best = -1, bestT = Infinity;
      for (let f = 0; f < m; f++) {
        const o = 9 * f;
        const ax = pos9[o], ay = pos9[o + 1], az = pos9[o + 2];
        const e1x = pos9[o + 3] - ax, e1y = pos9[o + 4] - ay, e1z = pos9[o + 5] - az;
        const e2x = pos9[o + 6] - ax, e2y = pos9[o + 7] - ay, e2z = pos9[o + 8] - az;
        const qx = dy * e2z - dz * e2y, qy = dz * e2x - dx * e2z, qz = dx * e2y - dy * e2x;
        const det = e1x * qx + e1y * qy + e1z * qz;
        if (det === 0) continue;
        const inv = 1 / det;
        const sx = ox - ax, sy = oy - ay, sz = oz - az;
        const u = (sx * qx + sy * qy + sz * qz) * inv;
        if (u < 0 || u > 1) continue;
        const rx = sy * e1z - sz * e1y, ry = sz * e1x - sx * e1z, rz = sx * e1y - sy * e1x;
        const v = (dx * rx + dy * ry + dz * rz) * inv;
        if (v < 0 || u + v > 1) continue;
        const t = (e2x * rx + e2y * ry + e2z * rz) * inv;
        if (t > camera.near && t < bestT) { bestT = t; best = f; }
      }
      return best;
    }
    function regionAt(x, y) {
      const f = faceAt(x, y);
      if (f < 0) return -1;
      return current ? current.labels[f] : f;
    }
    function project(p) {
      const v = new T.Vector3(p[0] / unit, p[1] / unit, p[2] / unit).project(camera);
      return [(v.x + 1) / 2 * canvas.clientWidth, (1 - v.y) / 2 * canvas.clientHeight];
    }

    // ------------------------------------------------ region information
    function describe(r) {
      const lab = current ? current.labels : null;
      let count = 0, area = 0, sx = 0, sy = 0, sz = 0;
      for (let f = 0; f < m; f++) {
        if (lab ? lab[f] !== r : f !== r) continue;
        count++;
        const x = cross[3 * f], y = cross[3 * f + 1], z = cross[3 * f + 2];
        area += Math.hypot(x, y, z) / 2;
        sx += x / 2; sy += y / 2; sz += z / 2;
      }
      const len = Math.hypot(sx, sy, sz);
      const n = len > 0 ? [sx / len, sy / len, sz / len] : null;
      let dev = 0;
      if (n) {
        let low = 1;
        for (let f = 0; f < m; f++) {
          if (lab ? lab[f] !== r : f !== r) continue;
          const x = cross[3 * f], y = cross[3 * f + 1], z = cross[3 * f + 2];
          const l = Math.hypot(x, y, z);
          if (l > 0) low = Math.min(low, (x * n[0] + y * n[1] + z * n[2]) / l);
        }
        dev = Math.acos(Math.max(-1, Math.min(1, low))) * 180 / Math.PI;
      }
      const nb = [];
      if (current) {
        const p = current.pairs;
        for (let i = 0; i < p.length; i += 2) {
          if (p[i] === r) nb.push(p[i + 1]); else if (p[i + 1] === r) nb.push(p[i]);
        }
        nb.sort((a, b) => a - b);
      }
      return { id: r, triangles: count, area, normal: n, max_deviation: n ? dev : null, neighbours: nb };
    }
    function listed(ids) {
      if (!ids.length) return "none";
      const head = ids.slice(0, 40).join(", ");
      return ids.length > 40 ? head + ", ... (" + ids.length + ")" : head + " (" + ids.length + ")";
    }
    function showInfo(r, pinned) {
      info.textContent = "";
      if (r < 0) { info.textContent = "hover or click a region"; return; }
      const d = describe(r);
      const rows = [
        [stage === "input" ? "triangle" : "region", String(d.id) + (pinned ? " (clicked)" : "")],
        ["triangles", d.triangles.toLocaleString("en")],
        ["area", d.area.toPrecision(6)],
        ["normal", d.normal ? d.normal.map((x) => x.toFixed(4)).join(", ") : "none"],
        ["largest deviation", d.max_deviation === null ? "-" : d.max_deviation.toFixed(2) + "\u00b0"],
        ["neighbours", stage === "input" ? "-" : listed(d.neighbours)],
      ];
      const st = surfaceText(r);
      if (st !== null) rows.splice(1, 0, ["surface", st]);
      const t = el("table", info);
      for (const [k, v] of rows) { const row = el("tr", t); el("th", row, k); el("td", row, v); }
    }
    let hoverPending = null;
    canvas.addEventListener("pointermove", (ev) => {
      if (pinned >= 0 || ev.buttons) return;
      if (hoverPending) return;
      hoverPending = [ev.offsetX, ev.offsetY];
      requestAnimationFrame(() => {
        const [x, y] = hoverPending;
        hoverPending = null;
        if (pinned < 0) showInfo(regionAt(x, y), false);
      });
    });
    let downAt = null;
    canvas.addEventListener("pointerdown", (ev) => { downAt = [ev.offsetX, ev.offsetY]; });
    canvas.addEventListener("pointerup", (ev) => {
      if (!downAt || Math.hypot(ev.offsetX - downAt[0], ev.offsetY - downAt[1]) > 3) return;
      const r = regionAt(ev.offsetX, ev.offsetY);
      pinned = r === pinned ? -1 : r;
      showInfo(r, pinned >= 0);
    });

    resize();
    setView([1, 1, 1]);
    update();
    window.meshsegViewer = {
      ready: true,
      stages: stageNames.slice(),
      setStage, setRegionAngle, regionCount, regionAt, project, setView, render, drawn,
      ray: rayAt,
      faceAt,
      stage: () => stage,
      regionAngle: () => angle,
      regionColors: () => {
        if (!current) return null;
        const out = [];
        for (let r = 0; r < current.count; r++) out.push([current.colors[3 * r], current.colors[3 * r + 1], current.colors[3 * r + 2]]);
        return out;
      },
      describe: (r) => describe(r),
      surfaceOf: (r) => surfaceText(r),
    };
    document.body.dataset.ready = "1";
  }

  start().catch(showError);
})();
