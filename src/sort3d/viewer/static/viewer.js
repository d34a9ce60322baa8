/* sort3d viewer: a scene document (native JSON) and grounding answers (result dicts) drawn with
 * three.js (global THREE from three.bundle.min.js). No network access in standalone mode; in served
 * mode it talks to the sort3d service endpoints (GET /scenes, GET /scenes/{id},
 * POST /scenes/{id}/ground). State for tests and tools: window.sort3dView.state(). */
(function () {
  'use strict';

  const COLOR = {
    target: 0xff1f5a,     // the answer
    anchor: 0x1e88ff,     // the objects it was related to
    candidate: 0xffa000,  // other ranked candidates (shaded by rank)
    route: 0x00b85c,      // waypoints and the route line
    free: 0x39c27a,
    plan: 0x444444,
    region: 0x8a6df0,
    expected: 0x00a651,   // the expected answer of a benchmark failure
  };
  const STRUCTURE_RE = /(^|[\s_-])(wall|walls|floor|floors|ceiling|ceilings)($|[\s_-])/i;
  const CEILING_RE = /(^|[\s_-])ceilings?($|[\s_-])/i;
  const MAX_LABELS = 40;
  const MAX_REGION_LABELS = 12;

  // ------------------------------------------------------------------------------------ helpers
  const isNum = (x) => typeof x === 'number' && Number.isFinite(x);
  const vec = (v, n) => Array.isArray(v) && v.length >= n && v.slice(0, n).every(isNum);
  const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
  const fmt = (x) => (isNum(x) ? (Number.isInteger(x) ? String(x) : x.toFixed(Math.abs(x) >= 100 ? 1 : 3)) : JSON.stringify(x));

  function collectInts(v, out) {
    if (Number.isInteger(v)) out.push(v);
    else if (Array.isArray(v)) v.forEach((x) => collectInts(x, out));
    return out;
  }
  const uniq = (xs) => Array.from(new Set(xs));

  function labelColor(label) {  // a stable colour for objects without color_rgb
    let h = 0;
    for (const ch of String(label)) h = (h * 31 + ch.charCodeAt(0)) >>> 0;
    return new THREE.Color().setHSL((h % 360) / 360, 0.45, 0.6);
  }

  /** One object of a scene document as {id, label, c, s, h, oriented, color, structure}; null when it has no box. */
  function boxOf(o) {
    if (!o || typeof o !== 'object' || !Number.isInteger(o.id)) return null;
    let c, s, h = 0, oriented = false;
    const obb = o.obb;
    if (obb && vec(obb.center, 3) && vec(obb.size, 3)) {
      c = obb.center; s = obb.size; h = isNum(obb.heading) ? obb.heading : 0; oriented = true;
    } else if (vec(o.center, 3) && vec(o.size, 3) && isNum(o.heading)) {
      c = o.center; s = o.size; h = o.heading; oriented = true;
    } else if (vec(o.aabb_min, 3) && vec(o.aabb_max, 3)) {
      c = [0, 1, 2].map((i) => (o.aabb_min[i] + o.aabb_max[i]) / 2);
      s = [0, 1, 2].map((i) => o.aabb_max[i] - o.aabb_min[i]);
    } else if (vec(o.center, 3) && vec(o.size, 3)) {
      c = o.center; s = o.size;
    } else return null;
    const label = typeof o.label === 'string' && o.label.trim() ? o.label.trim() : `object ${o.id}`;
    const color = vec(o.color_rgb, 3)
      ? new THREE.Color(o.color_rgb[0] / 255, o.color_rgb[1] / 255, o.color_rgb[2] / 255)
      : labelColor(label);
    return {
      id: o.id, label, c: c.slice(0, 3), s: s.map((x) => Math.max(Math.abs(x), 0.01)), h, oriented, color,
      structure: STRUCTURE_RE.test(label), ceiling: CEILING_RE.test(label), caption: o.caption || null,
    };
  }

  function corners2d(b) {  // footprint corners of a box
    const ch = Math.cos(b.h), sh = Math.sin(b.h), hx = b.s[0] / 2, hy = b.s[1] / 2;
    return [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]].map(([x, y]) => [b.c[0] + ch * x - sh * y, b.c[1] + sh * x + ch * y]);
  }

  function convexHull(pts) {  // monotone chain, [[x, y]] -> counter-clockwise hull
    const p = pts.slice().sort((a, b) => a[0] - b[0] || a[1] - b[1]);
    if (p.length < 3) return p;
    const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    const lower = [], upper = [];
    for (const q of p) { while (lower.length >= 2 && cross(lower[lower.length - 2], lower[lower.length - 1], q) <= 0) lower.pop(); lower.push(q); }
    for (let i = p.length - 1; i >= 0; i--) { const q = p[i]; while (upper.length >= 2 && cross(upper[upper.length - 2], upper[upper.length - 1], q) <= 0) upper.pop(); upper.push(q); }
    return lower.slice(0, -1).concat(upper.slice(0, -1));
  }

  /** Anchor ids of one trace step: from the evidence (anchor_id, anchor_ids, anchor_a_id ...) and the
   * resolved anchor arguments that are ids. top: only the best-ranked candidate's evidence. */
  function anchorsOfStep(t, top) {
    const out = [];
    const ev = Array.isArray(t.evidence) ? t.evidence : [];
    for (const e of top ? ev.slice(0, 1) : ev) {
      if (!e || typeof e !== 'object') continue;
      for (const k of Object.keys(e)) if (/^anchor/.test(k) && /_ids?$/.test(k)) collectInts(e[k], out);
    }
    if (!out.length || !top) {
      const ra = t.resolved_args && typeof t.resolved_args === 'object' ? t.resolved_args : {};
      for (const k of Object.keys(ra)) if (/^(anchor|anchors|reference|relative_to)/.test(k)) collectInts(ra[k], out);
    }
    return uniq(out);
  }

  function statusOf(r) {
    if (typeof r.status === 'string' && r.status) return r.status;
    if (r.target_id != null || (r.steps && r.steps.length)) return 'found';
    return 'not_found';
  }

  function optionIds(r) {
    const out = [];
    for (const o of [].concat(Array.isArray(r.options) ? r.options : [], Array.isArray(r.alternatives) ? r.alternatives : [])) {
      if (Number.isInteger(o)) out.push(o);
      else if (o && typeof o === 'object') collectInts(o.id ?? o.ids ?? o.target_id ?? [], out);
    }
    return out;
  }

  /** The highlight sets of a whole answer. */
  function answerHighlights(r) {
    let target = [];
    if (Array.isArray(r.steps) && r.steps.length) r.steps.forEach((s) => collectInts(s.ids || [], target));
    else if (Number.isInteger(r.target_id)) target = [r.target_id];
    let anchors = [];
    for (const t of Array.isArray(r.trace) ? r.trace : []) if (t && t.op === 'call') anchors.push(...anchorsOfStep(t, true));
    target = uniq(target);
    anchors = uniq(anchors).filter((i) => !target.includes(i));
    const ranked = (Array.isArray(r.candidates) ? r.candidates : []).map((c) => c && c.id).filter(Number.isInteger);
    let candidates = uniq(optionIds(r).concat(ranked)).filter((i) => !target.includes(i) && !anchors.includes(i));
    const expected = Number.isInteger(r.expected_id) ? [r.expected_id] : [];
    return { target, anchors, candidates: candidates.slice(0, 30), expected };
  }

  function stepHighlights(t) {
    const ids = collectInts(t.ids || [], []);
    const target = ids.slice(0, 1);
    const anchors = anchorsOfStep(t, false).filter((i) => !target.includes(i));
    const candidates = ids.slice(1).filter((i) => !anchors.includes(i));
    return { target, anchors, candidates: candidates.slice(0, 30), expected: [] };
  }

  // ------------------------------------------------------------------------------------ the 3D view
  class View {
    constructor(canvasHost, labelHost) {
      this.host = canvasHost;
      this.labelHost = labelHost;
      this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
      this.renderer.setPixelRatio(window.devicePixelRatio || 1);
      this.renderer.setClearColor(0xf4f5f7, 1);
      canvasHost.appendChild(this.renderer.domElement);
      THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
      this.camera = new THREE.PerspectiveCamera(50, 1, 0.05, 500);
      this.camera.up.set(0, 0, 1);
      this.scene3 = new THREE.Scene();
      this.scene3.add(new THREE.AmbientLight(0xffffff, 1.6));
      const sun = new THREE.DirectionalLight(0xffffff, 1.4);
      sun.position.set(0.4, -0.6, 1);
      this.scene3.add(sun);
      this.controls = new THREE.OrbitControls(this.camera, this.renderer.domElement);
      this.controls.addEventListener('change', () => this.requestRender());
      this.layers = {};
      this.boxes = []; this.byId = new Map(); this.instanceOf = []; this.hlGroup = null;
      this.visible = { free: true, plan: true, structure: true, grid: true, labels: true };
      this.hoverId = null;
      this.pending = false;
      this.rendered = 0;
      this.labelEls = [];
      this.raycaster = new THREE.Raycaster();
      const ro = new ResizeObserver(() => this.resize());
      ro.observe(canvasHost);
      this.resize();
      // a software GL context can be lost (GPU process restart): redraw when it comes back
      this.lost = false; this.contextLosses = 0;
      this.renderer.domElement.addEventListener('webglcontextlost', (e) => { e.preventDefault(); this.lost = true; this.contextLosses += 1; });
      this.renderer.domElement.addEventListener('webglcontextrestored', () => { this.lost = false; this.requestRender(); });
      this.renderer.domElement.addEventListener('pointermove', (e) => this.onHover(e));
      this.renderer.domElement.addEventListener('pointerleave', () => { this.hoverId = null; this.requestRender(); });
    }

    resize() {
      const w = Math.max(this.host.clientWidth, 50), h = Math.max(this.host.clientHeight, 50);
      this.renderer.setSize(w, h, false);
      this.renderer.domElement.style.width = w + 'px';
      this.renderer.domElement.style.height = h + 'px';
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
      this.requestRender();
    }

    requestRender() {
      if (this.pending) return;
      this.pending = true;
      requestAnimationFrame(() => { this.pending = false; this.renderNow(); });
    }

    renderNow() {
      if (this.lost) return;
      this.renderer.render(this.scene3, this.camera);
      this.updateLabels();
      this.rendered += 1;
    }

    clearLayer(name) {
      const g = this.layers[name];
      if (!g) return;
      this.scene3.remove(g);
      g.traverse((o) => { if (o.geometry) o.geometry.dispose(); if (o.material) [].concat(o.material).forEach((m) => m.dispose()); });
      delete this.layers[name];
    }

    setLayer(name, group) {
      this.clearLayer(name);
      this.layers[name] = group;
      group.visible = this.visible[name] !== false;
      this.scene3.add(group);
    }

    setVisible(name, on) {
      this.visible[name] = on;
      if (name === 'grid') { for (const k of ['grid']) if (this.layers[k]) this.layers[k].visible = on; }
      else if (name === 'structure') { if (this.layers.structure) this.layers.structure.visible = on; }
      else if (this.layers[name]) this.layers[name].visible = on;
      this.requestRender();
    }

    /** Build every object box, the floor plan, free space, grid and axes from a scene document. */
    setScene(doc, keepCamera) {
      const objs = Array.isArray(doc && doc.objects) ? doc.objects : [];
      this.boxes = []; this.byId = new Map(); this.skipped = 0;
      for (const o of objs) {
        const b = boxOf(o);
        if (b && !this.byId.has(b.id)) { this.boxes.push(b); this.byId.set(b.id, b); } else this.skipped += 1;
      }
      const solid = this.boxes.filter((b) => !b.structure), struct = this.boxes.filter((b) => b.structure && !b.ceiling);
      const unit = new THREE.BoxGeometry(1, 1, 1);
      const m4 = new THREE.Matrix4(), q = new THREE.Quaternion(), zAxis = new THREE.Vector3(0, 0, 1);
      const place = (mesh, list) => {
        list.forEach((b, k) => {
          q.setFromAxisAngle(zAxis, b.h);
          m4.compose(new THREE.Vector3(...b.c), q, new THREE.Vector3(...b.s));
          mesh.setMatrixAt(k, m4);
          mesh.setColorAt(k, b.color);
        });
        mesh.instanceMatrix.needsUpdate = true;
        if (mesh.instanceColor) mesh.instanceColor.needsUpdate = true;
      };
      const objects = new THREE.Group();
      this.objMat = new THREE.MeshLambertMaterial({ transparent: true, opacity: 0.88 });
      this.objMesh = new THREE.InstancedMesh(unit, this.objMat, Math.max(solid.length, 1));
      this.objMesh.count = solid.length;
      place(this.objMesh, solid);
      this.objMesh.userData.list = solid;
      objects.add(this.objMesh);
      objects.add(this.edges(solid, 0.55));
      this.setLayer('objects', objects);

      const structure = new THREE.Group();
      const sMat = new THREE.MeshLambertMaterial({ transparent: true, opacity: 0.16, depthWrite: false });
      this.structMesh = new THREE.InstancedMesh(unit.clone(), sMat, Math.max(struct.length, 1));
      this.structMesh.count = struct.length;
      place(this.structMesh, struct);
      this.structMesh.userData.list = struct;
      this.structMesh.renderOrder = 2;
      structure.add(this.structMesh);
      structure.add(this.edges(struct, 0.8));
      this.setLayer('structure', structure);

      // extent of the scene
      const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
      for (const b of this.boxes) for (let i = 0; i < 3; i++) { lo[i] = Math.min(lo[i], b.c[i] - b.s[i] / 2); hi[i] = Math.max(hi[i], b.c[i] + b.s[i] / 2); }
      if (!this.boxes.length) { lo.fill(-1); hi.fill(1); lo[2] = 0; }
      const bottoms = solid.map((b) => b.c[2] - b.s[2] / 2).sort((a, b) => a - b);
      const floors = this.boxes.filter((b) => /floor/i.test(b.label));
      this.floorZ = floors.length ? Math.min(...floors.map((b) => b.c[2] + b.s[2] / 2))
        : bottoms.length ? bottoms[Math.floor(bottoms.length * 0.05)] : lo[2];
      this.lo = lo; this.hi = hi;

      this.buildFreeSpace(doc);
      this.buildPlan(doc, struct, solid);
      this.buildGrid();
      if (!keepCamera) this.frameAll();
      this.requestRender();
    }

    edges(list, darken) {
      const pos = new Float32Array(list.length * 24 * 3), col = new Float32Array(list.length * 24 * 3);
      const E = [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [0, 4], [1, 5], [2, 6], [3, 7]];
      let k = 0;
      for (const b of list) {
        const fp = corners2d(b), z0 = b.c[2] - b.s[2] / 2, z1 = b.c[2] + b.s[2] / 2;
        const P = fp.map(([x, y]) => [x, y, z0]).concat(fp.map(([x, y]) => [x, y, z1]));
        const c = b.color.clone().multiplyScalar(darken);
        for (const [a, d] of E) for (const p of [P[a], P[d]]) { pos.set(p, k * 3); col.set([c.r, c.g, c.b], k * 3); k++; }
      }
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
      g.setAttribute('color', new THREE.BufferAttribute(col, 3));
      return new THREE.LineSegments(g, new THREE.LineBasicMaterial({ vertexColors: true, transparent: true, opacity: 0.9 }));
    }

    buildFreeSpace(doc) {
      const fs = Array.isArray(doc && doc.free_space) ? doc.free_space : [];
      const g = new THREE.Group();
      const pts = fs.filter((p) => vec(p, 3));
      this.nFree = pts.length;
      if (pts.length) {
        const arr = new Float32Array(pts.length * 3);
        pts.forEach((p, k) => arr.set([p[0], p[1], p[2] + 0.01], k * 3));
        const geo = new THREE.BufferGeometry();
        geo.setAttribute('position', new THREE.BufferAttribute(arr, 3));
        g.add(new THREE.Points(geo, new THREE.PointsMaterial({ color: COLOR.free, size: 0.035, transparent: true, opacity: 0.55, depthWrite: false })));
      }
      this.setLayer('free', g);
    }

    /** Floor plan: the room outline (hull of walls/floor, else of the free space, else of every object)
     * and the regions of the scene as outlines at floor height. */
    buildPlan(doc, struct, solid) {
      const g = new THREE.Group();
      const z = this.floorZ + 0.004;
      let pts = struct.flatMap(corners2d);
      this.planSource = 'walls/floor';
      if (pts.length < 3 && this.nFree >= 3) { pts = (doc.free_space || []).filter((p) => vec(p, 3)).map((p) => [p[0], p[1]]); this.planSource = 'free space'; }
      if (pts.length < 3) { pts = solid.flatMap(corners2d); this.planSource = 'objects'; }
      const loop = (ring, color, width) => {
        const geo = new THREE.BufferGeometry().setFromPoints(ring.map(([x, y]) => new THREE.Vector3(x, y, z)));
        return new THREE.LineLoop(geo, new THREE.LineBasicMaterial({ color, linewidth: width }));
      };
      if (pts.length >= 3) g.add(loop(convexHull(pts), COLOR.plan, 2));
      this.regions = [];
      for (const r of Array.isArray(doc && doc.regions) ? doc.regions : []) {
        if (!r || !vec(r.center, 3) || !vec(r.size, 3)) continue;
        const b = { c: r.center, s: r.size, h: isNum(r.heading) ? r.heading : 0 };
        g.add(loop(corners2d(b), COLOR.region, 1));
        this.regions.push({ id: r.id, label: r.label || `region ${r.id}`, c: [r.center[0], r.center[1], z] });
      }
      this.setLayer('plan', g);
    }

    buildGrid() {
      const g = new THREE.Group();
      const span = Math.max(this.hi[0] - this.lo[0], this.hi[1] - this.lo[1], 2);
      const size = Math.ceil(span + 2);
      const grid = new THREE.GridHelper(size, size, 0xb8bcc4, 0xdadde2);
      grid.rotation.x = Math.PI / 2;
      grid.position.set(Math.round((this.lo[0] + this.hi[0]) / 2), Math.round((this.lo[1] + this.hi[1]) / 2), this.floorZ - 0.002);
      g.add(grid);
      const axes = new THREE.AxesHelper(1);
      axes.position.set(0, 0, this.floorZ);
      g.add(axes);
      this.setLayer('grid', g);
    }

    frameAll() {
      const lo = this.lo, hi = this.hi;
      const c = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, this.floorZ + 0.3);
      const r = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1);
      const dist = r / (2 * Math.tan((this.camera.fov * Math.PI) / 360)) * (r > 12 ? 0.9 : 1.15);
      this.camera.position.set(c.x + dist * 0.35, c.y - dist * 0.75, c.z + dist * 0.75);
      this.camera.near = Math.max(0.01, dist / 500); this.camera.far = dist * 20;
      this.camera.updateProjectionMatrix();
      this.controls.target.copy(c);
      this.controls.update();
    }

    frameIds(ids) {
      const bs = ids.map((i) => this.byId.get(i)).filter(Boolean);
      if (!bs.length) return this.frameAll();
      const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
      for (const b of bs) for (let i = 0; i < 3; i++) { lo[i] = Math.min(lo[i], b.c[i] - b.s[i] / 2); hi[i] = Math.max(hi[i], b.c[i] + b.s[i] / 2); }
      const c = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
      const r = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1.5);
      const dir = this.camera.position.clone().sub(this.controls.target).normalize();
      this.camera.position.copy(c.clone().add(dir.multiplyScalar(r * 2.2)));
      this.controls.target.copy(c);
      this.controls.update();
    }

    /** Highlight: {target: [ids], anchors: [ids], candidates: [ids ranked]}; null clears. */
    setHighlight(h) {
      this.clearLayer('highlight');
      this.highlight = h || { target: [], anchors: [], candidates: [] };
      const g = new THREE.Group();
      this.highlight.expected = this.highlight.expected || [];
      const n = this.highlight.target.length + this.highlight.anchors.length + this.highlight.candidates.length + this.highlight.expected.length;
      const dim = n > 0;
      this.objMat.opacity = dim ? 0.22 : 0.88;
      this.objMat.depthWrite = !dim;
      this.objMat.needsUpdate = true;
      const add = (id, color, grow, strong) => {
        const b = this.byId.get(id);
        if (!b) return;
        const geo = new THREE.BoxGeometry(b.s[0] * grow, b.s[1] * grow, b.s[2] * grow);
        const pos = new THREE.Vector3(...b.c);
        const solidMesh = new THREE.Mesh(geo, new THREE.MeshBasicMaterial({ color, transparent: !strong, opacity: strong ? 1 : 0.85 }));
        solidMesh.position.copy(pos); solidMesh.rotation.z = b.h; solidMesh.renderOrder = 5;
        g.add(solidMesh);
        // seen through whatever hides it: a ghost fill and the edges, drawn without depth test
        const ghost = new THREE.Mesh(geo.clone(), new THREE.MeshBasicMaterial({ color, transparent: true, opacity: strong ? 0.45 : 0.25, depthTest: false, depthWrite: false }));
        ghost.position.copy(pos); ghost.rotation.z = b.h; ghost.renderOrder = 10;
        g.add(ghost);
        const edges = new THREE.LineSegments(new THREE.EdgesGeometry(geo), new THREE.LineBasicMaterial({ color: new THREE.Color(color).multiplyScalar(0.6), depthTest: false }));
        edges.position.copy(pos); edges.rotation.z = b.h; edges.renderOrder = 11;
        g.add(edges);
      };
      const N = this.highlight.candidates.length;
      this.highlight.candidates.forEach((id, k) => {
        const c = new THREE.Color(COLOR.candidate).lerp(new THREE.Color(0xe6dccb), N > 1 ? (0.75 * k) / (N - 1) : 0);
        add(id, c, 1.005, false);
      });
      this.highlight.anchors.forEach((id) => add(id, COLOR.anchor, 1.01, true));
      this.highlight.target.forEach((id) => add(id, COLOR.target, 1.015, true));
      for (const id of this.highlight.expected || []) {  // the expected answer (bench failures): an outline
        const b = this.byId.get(id);
        if (!b) continue;
        const geo = new THREE.BoxGeometry(b.s[0] * 1.06, b.s[1] * 1.06, b.s[2] * 1.06);
        const e = new THREE.LineSegments(new THREE.EdgesGeometry(geo), new THREE.LineBasicMaterial({ color: COLOR.expected, depthTest: false }));
        e.position.set(...b.c); e.rotation.z = b.h; e.renderOrder = 12;
        g.add(e);
        geo.dispose();
      }
      this.setLayer('highlight', g);
      this.requestRender();
    }

    setRoute(steps, start) {
      const g = new THREE.Group();
      const z = this.floorZ + 0.06;
      const pts = [];
      this.waypoints = [];
      if (start && isNum(start.x) && isNum(start.y)) {  // the robot: a square marker where the route starts
        const p0 = new THREE.Vector3(start.x, start.y, z);
        pts.push(p0);
        const m = new THREE.Mesh(new THREE.BoxGeometry(0.3, 0.3, 0.02), new THREE.MeshBasicMaterial({ color: 0x1d2330, depthTest: false, transparent: true }));
        m.position.copy(p0); m.rotation.z = isNum(start.yaw) ? start.yaw : 0; m.renderOrder = 12;
        g.add(m);
        this.waypoints.push({ k: 'robot', p: p0, status: 'start' });
      }
      (steps || []).forEach((s, k) => {
        const w = s && s.waypoint;
        if (!w || !isNum(w.x) || !isNum(w.y)) return;
        const p = new THREE.Vector3(w.x, w.y, z);
        pts.push(p);
        const yaw = isNum(w.yaw) ? w.yaw : 0;
        // a waypoint's own status: ok green, unusable red, usable with a caveat amber
        const st = String(s.status || (w.status ?? 'ok'));
        const col = st === 'ok' ? COLOR.route : /unreachable|no_free_space|error/.test(st) ? 0xd32f2f : 0xe0a000;
        const arrow = new THREE.ArrowHelper(new THREE.Vector3(Math.cos(yaw), Math.sin(yaw), 0), p, 0.75, col, 0.3, 0.24);
        arrow.renderOrder = 12;
        arrow.traverse((o) => { if (o.material) { o.material.depthTest = false; o.material.transparent = true; } });
        g.add(arrow);
        this.waypoints.push({ k: k + 1, p, status: s.status });
      });
      // the route: flat ribbons between consecutive points (GL lines are one pixel wide)
      const ribbon = (a, b, width, color, opacity) => {
        const d = b.clone().sub(a), len = Math.hypot(d.x, d.y);
        if (len < 1e-6) return;
        const m = new THREE.Mesh(new THREE.BoxGeometry(len, width, 0.01), new THREE.MeshBasicMaterial({ color, depthTest: false, transparent: true, opacity }));
        m.position.copy(a.clone().add(b).multiplyScalar(0.5));
        m.rotation.z = Math.atan2(d.y, d.x);
        m.renderOrder = 12;
        g.add(m);
      };
      for (let i = 1; i < pts.length; i++) ribbon(pts[i - 1], pts[i], 0.07, COLOR.route, 0.9);
      // each waypoint tied to the object it goes to, faintly
      (steps || []).forEach((s) => {
        const w = s && s.waypoint;
        const b = s && Array.isArray(s.ids) && this.byId.get(s.ids[0]);
        if (w && b && isNum(w.x) && isNum(w.y)) ribbon(new THREE.Vector3(w.x, w.y, z), new THREE.Vector3(b.c[0], b.c[1], z), 0.025, COLOR.route, 0.45);
      });
      this.setLayer('route', g);
      this.requestRender();
    }

    project(p) {
      const v = new THREE.Vector3(p[0], p[1], p[2]).project(this.camera);
      const r = this.renderer.domElement.getBoundingClientRect();
      return { x: r.left + ((v.x + 1) / 2) * r.width, y: r.top + ((1 - v.y) / 2) * r.height, z: v.z, inside: Math.abs(v.x) <= 1 && Math.abs(v.y) <= 1 && v.z < 1 };
    }

    updateLabels() {
      const want = [];
      if (this.visible.labels && this.highlight) {
        for (const [role, ids] of [['target', this.highlight.target], ['anchor', this.highlight.anchors], ['expected', this.highlight.expected || []], ['candidate', this.highlight.candidates.slice(0, 8)]])
          for (const id of ids) { const b = this.byId.get(id); if (b) want.push({ text: `${b.label} ${b.id}`, p: [b.c[0], b.c[1], b.c[2] + b.s[2] / 2], cls: role }); }
      }
      if (this.visible.labels && this.waypoints) for (const w of this.waypoints) want.push({ text: `${w.k}`, p: [w.p.x, w.p.y, w.p.z + 0.15], cls: 'waypoint' });
      // region names only while they stay readable (a 20-room house gets outlines only)
      if (this.visible.plan && this.visible.labels && this.regions && this.regions.length <= MAX_REGION_LABELS)
        for (const r of this.regions) want.push({ text: r.label, p: r.c, cls: 'region' });
      if (this.hoverId != null) {
        const b = this.byId.get(this.hoverId);
        if (b) want.push({ text: `${b.label} ${b.id}` + (b.caption ? ` — ${b.caption}` : ''), p: [b.c[0], b.c[1], b.c[2] + b.s[2] / 2], cls: 'hover' });
      }
      const shown = want.slice(0, MAX_LABELS);
      while (this.labelEls.length < shown.length) { const d = document.createElement('div'); this.labelHost.appendChild(d); this.labelEls.push(d); }
      const host = this.labelHost.getBoundingClientRect();
      this.labelEls.forEach((el, k) => {
        const w = shown[k];
        if (!w) { el.style.display = 'none'; return; }
        const s = this.project(w.p);
        if (!s.inside) { el.style.display = 'none'; return; }
        el.className = 'label ' + w.cls;
        el.textContent = w.text;
        el.style.display = 'block';
        el.style.left = (s.x - host.left) + 'px';
        el.style.top = (s.y - host.top) + 'px';
      });
    }

    onHover(e) {
      const r = this.renderer.domElement.getBoundingClientRect();
      const m = new THREE.Vector2(((e.clientX - r.left) / r.width) * 2 - 1, -((e.clientY - r.top) / r.height) * 2 + 1);
      this.raycaster.setFromCamera(m, this.camera);
      const targets = [this.objMesh].concat(this.visible.structure ? [this.structMesh] : []).filter(Boolean);
      const hit = this.raycaster.intersectObjects(targets, false)[0];
      const id = hit && hit.instanceId != null ? hit.object.userData.list[hit.instanceId].id : null;
      if (id !== this.hoverId) { this.hoverId = id; this.requestRender(); }
    }
  }

  // ------------------------------------------------------------------------------------ the page
  const $ = (sel) => document.querySelector(sel);

  class App {
    constructor(data) {
      this.data = data;
      this.view = new View($('#view'), $('#labels'));
      this.sceneDoc = null; this.answers = []; this.current = -1; this.step = null;
      this.ready = false; this.revision = null; this.error = null;
      for (const el of document.querySelectorAll('[data-toggle]')) {
        el.addEventListener('change', () => this.view.setVisible(el.dataset.toggle, el.checked));
        this.view.visible[el.dataset.toggle] = el.checked;
      }
      $('#answer-select').addEventListener('change', (e) => this.showAnswer(Number(e.target.value)));
      $('#btn-frame').addEventListener('click', () => { const h = this.view.highlight; this.view.frameIds(h ? h.target.concat(h.anchors) : []); });
      $('#btn-reset').addEventListener('click', () => { this.view.frameAll(); });
      window.addEventListener('hashchange', () => this.applyHash());
    }

    setScene(doc, revision, keepCamera) {
      this.sceneDoc = doc;
      this.revision = revision ?? null;
      this.view.setScene(doc, keepCamera);
      const n = this.view.boxes.length;
      $('#scene-title').textContent = String(doc.scene_id ?? 'scene');
      $('#scene-meta').textContent = `${n} objects` + (this.view.skipped ? ` (${this.view.skipped} without a box skipped)` : '') +
        ` · ${this.view.nFree} free-space points` + (revision != null ? ` · revision ${revision}` : '');
      if (this.current >= 0) this.showAnswer(this.current, true);
    }

    setAnswers(list, index) {
      this.answers = Array.isArray(list) ? list.filter((r) => r && typeof r === 'object') : [];
      const sel = $('#answer-select');
      sel.innerHTML = this.answers.map((r, k) => `<option value="${k}">${k + 1}. ${esc(r.utterance ?? '(no utterance)')}</option>`).join('');
      $('#answer-picker').style.display = this.answers.length > 1 ? '' : 'none';
      if (this.answers.length) this.showAnswer(Math.min(index || 0, this.answers.length - 1));
      else { this.current = -1; this.renderAnswer(null); }
    }

    showAnswer(k, keep) {
      if (!(k >= 0 && k < this.answers.length)) return;
      this.current = k;
      $('#answer-select').value = String(k);
      if (!keep) this.step = null;
      this.renderAnswer(this.answers[k]);
    }

    renderAnswer(r) {
      const summary = $('#answer'), trace = $('#trace'), route = $('#route');
      if (!r) {
        summary.innerHTML = '<p class="muted">No request yet.</p>'; trace.innerHTML = ''; route.innerHTML = '';
        this.view.setHighlight(null); this.view.setRoute([], null);
        return;
      }
      const status = statusOf(r);
      const label = (id) => { const b = this.view.byId.get(id); return b ? `${esc(b.label)} ${id}` : `${id} (not in this scene)`; };
      let html = `<div class="utterance">“${esc(r.utterance ?? '')}”</div>`;
      html += `<div class="status ${esc(status)}">${esc(status.replace('_', ' '))}</div>`;
      const guess = status === 'found' ? 'answer' : 'best guess';  // a robot acts only on found
      if (Number.isInteger(r.target_id)) html += `<div class="answer-line"><span class="sw target"></span>${guess}: <b>${label(r.target_id)}</b></div>`;
      else if (!(r.steps && r.steps.length)) html += '<div class="answer-line">answer: <b>none</b></div>';
      if (Number.isInteger(r.expected_id)) html += `<div class="answer-line"><span class="sw expected"></span>expected: <b>${label(r.expected_id)}</b>${r.expected_id === r.target_id ? ' (correct)' : ' (benchmark failure)'}</div>`;
      if (Array.isArray(r.mismatches) && r.mismatches.length) {
        html += '<ul class="mismatches">' + r.mismatches.map((m) => `<li><b>${esc(m.role ?? '')}</b> “${esc(m.phrase ?? '')}” (${esc(m.kind ?? '')})${m.detail ? ': ' + esc(m.detail) : ''}</li>`).join('') + '</ul>';
      }
      if (r.question) html += `<div class="question">${esc(r.question)}</div>`;
      const choice = (o) => (o && typeof o === 'object'
        ? `${Number.isInteger(o.id) ? label(o.id) : esc(o.label ?? '')}${o.description ? ': ' + esc(o.description) : ''}`
        : esc(o));
      for (const [name, list] of [['options', r.options], ['alternatives', r.alternatives]]) {
        if (Array.isArray(list) && list.length)
          html += `<div class="options"><span class="muted">${name}</span><ul>` + list.map((o) => `<li>${choice(o)}</li>`).join('') + '</ul></div>';
      }
      for (const n of r.verdict_notes || []) html += `<div class="note">${esc(n)}</div>`;
      for (const e of r.errors || []) html += `<div class="error">${esc(e)}</div>`;
      for (const n of r.notes || []) html += `<div class="note">${esc(n)}</div>`;
      if (r.revision != null && this.revision != null && r.revision !== this.revision)
        html += `<div class="note">computed on revision ${esc(r.revision)}; the scene is now at revision ${esc(this.revision)}</div>`;
      if (r.ignored_words && r.ignored_words.length) html += `<div class="note">ignored words: ${esc(r.ignored_words.join(', '))}</div>`;
      const cands = (r.candidates || []).filter((c) => c && Number.isInteger(c.id));
      if (cands.length) {
        html += '<div class="cands"><div class="muted">ranked candidates</div>' + cands.slice(0, 8).map((c, k) =>
          `<span class="cand" data-id="${c.id}">${k + 1}. ${label(c.id)}${isNum(c.score) ? ` <small>${fmt(c.score)}</small>` : ''}</span>`).join('') + '</div>';
      }
      html += `<div class="muted small">engine ${esc(r.engine ?? '?')} · ${isNum(r.latency_ms) ? r.latency_ms.toFixed(1) + ' ms' : ''}${r.revision != null ? ' · revision ' + esc(r.revision) : ''}</div>`;
      summary.innerHTML = html;

      const steps = Array.isArray(r.steps) ? r.steps : [];
      route.innerHTML = steps.length ? '<h3>Route</h3><ol>' + steps.map((s) => {
        const w = s.waypoint || {};
        const where = isNum(w.x) ? `(${w.x.toFixed(2)}, ${w.y.toFixed(2)}) yaw ${isNum(w.yaw) ? w.yaw.toFixed(2) : '?'}` : 'no waypoint';
        return `<li><b>${esc(s.command ?? '')}</b> ${(s.ids || []).map(label).join(' and ')}: ${where} <span class="st ${esc(s.status ?? '')}">${esc(s.status ?? '')}</span>${w.reason ? `<div class="note">${esc(w.reason)}</div>` : ''}</li>`;
      }).join('') + '</ol>' : '';

      const tr = Array.isArray(r.trace) ? r.trace : [];
      trace.innerHTML = tr.map((t, k) => {
        const args = t.resolved_args && Object.keys(t.resolved_args).length ? t.resolved_args : t.args || {};
        const argText = Object.entries(args).map(([a, v]) => `${esc(a)}=${esc(typeof v === 'string' ? v : JSON.stringify(v))}`).join(', ');
        const ids = collectInts(t.ids || [], []);
        const ev = (Array.isArray(t.evidence) ? t.evidence : []).slice(0, 3).map((e, j) => {
          if (!e || typeof e !== 'object') return '';
          const nums = Object.entries(e).filter(([, v]) => isNum(v) || typeof v === 'boolean').map(([a, v]) => `${esc(a)} ${esc(fmt(v))}`).join(', ');
          return `<div class="ev">${ids[j] != null ? label(ids[j]) : '#' + (j + 1)}: ${nums}</div>`;
        }).join('');
        const head = t.tool ? esc(t.tool) : esc(t.op ?? 'step');
        return `<li class="step${t.error ? ' failed' : ''}${t.skipped ? ' skipped' : ''}" data-step="${k}" tabindex="0" title="show this step's objects">` +
          `<div class="step-head"><span class="op">${esc(t.op ?? '')}</span> <b>${head}</b>(${argText})${t.out ? ` → ${esc(t.out)}` : ''}</div>` +
          `<div class="ids">ids: ${ids.slice(0, 10).map(label).join(', ') || '—'}${t.n_ids > 10 ? ` … (${t.n_ids})` : ''}${t.holds != null ? ` · holds ${esc(t.holds)}` : ''}</div>` +
          ev + (t.message ? `<div class="msg">${esc(t.message)}</div>` : '') + (t.error ? `<div class="error">${esc(t.error)}</div>` : '') + '</li>';
      }).join('');
      for (const li of trace.querySelectorAll('li.step')) {
        const toggle = () => { const k = Number(li.dataset.step); this.selectStep(this.step === k ? null : k); };
        li.addEventListener('click', toggle);
        li.addEventListener('keydown', (e) => { if (e.key === 'Enter' || e.key === ' ') { e.preventDefault(); toggle(); } });
      }
      $('#trace-title').textContent = `Program trace (${tr.length} step${tr.length === 1 ? '' : 's'})`;
      this.view.setRoute(steps, r.robot_pose || this.data.robot_pose || null);
      this.selectStep(this.step);
    }

    selectStep(k) {
      const r = this.answers[this.current];
      const tr = r && Array.isArray(r.trace) ? r.trace : [];
      this.step = k != null && tr[k] ? k : null;
      for (const li of document.querySelectorAll('#trace li.step')) li.classList.toggle('selected', Number(li.dataset.step) === this.step);
      this.view.setHighlight(r ? (this.step != null ? stepHighlights(tr[this.step]) : answerHighlights(r)) : null);
      $('#step-note').textContent = this.step != null ? `showing step ${this.step + 1}; click it again for the answer` : '';
      this.markReady();
    }

    markReady() {
      // ready once a frame with the current scene and highlight has been drawn
      const n = this.view.rendered;
      const check = () => { if (this.view.rendered > n && !this.view.lost) this.ready = true; else requestAnimationFrame(check); };
      this.ready = false;
      requestAnimationFrame(check);
    }

    applyHash() {
      const m = /(?:^|[#&])answer=(\d+)/.exec(location.hash);
      const s = /(?:^|[#&])step=(\d+)/.exec(location.hash);
      if (m) this.showAnswer(Number(m[1]));
      if (s) this.selectStep(Number(s[1]));
    }

    state() {
      const r = this.answers[this.current];
      const h = this.view.highlight || { target: [], anchors: [], candidates: [], expected: [] };
      return {
        ready: this.ready && this.sceneDoc != null,
        scene_id: this.sceneDoc ? String(this.sceneDoc.scene_id ?? 'scene') : null,
        n_boxes: this.view.boxes.length,
        target_id: r && Number.isInteger(r.target_id) ? r.target_id : null,
        highlighted: { target: h.target.slice(), anchors: h.anchors.slice(), candidates: h.candidates.slice(), expected: (h.expected || []).slice() },
        steps: r && Array.isArray(r.trace) ? r.trace.length : 0,
        route: r && Array.isArray(r.steps) ? r.steps.length : 0,
        status: r ? statusOf(r) : null,
        answer_index: this.current,
        n_answers: this.answers.length,
        selected_step: this.step,
        revision: this.revision,
        error: this.error,
        context_losses: this.view.contextLosses,
        layers: { ...this.view.visible },
        hover: this.view.hoverId,
      };
    }
  }

  // ------------------------------------------------------------------------------------ served mode
  // a bearer token for a service bound beyond loopback: #token=... in the page URL (never sent in a URL)
  const TOKEN = (() => { const m = /(?:^|[#&])token=([^&]+)/.exec(location.hash); return m ? decodeURIComponent(m[1]) : null; })();

  async function getJSON(url, opts) {
    opts = opts || {};
    if (TOKEN) opts = { ...opts, headers: { ...(opts.headers || {}), Authorization: `Bearer ${TOKEN}` } };
    const res = await fetch(url, opts);
    if (res.status === 401) throw new Error('401: the service needs a bearer token: open this page as /#token=YOUR_TOKEN');
    let body = null;
    try { body = await res.json(); } catch (e) { body = null; }
    if (!res.ok) {
      const d = body && body.detail;
      throw new Error(`${res.status}: ${typeof d === 'string' ? d : JSON.stringify(d ?? body)}`);
    }
    return body;
  }

  function sceneIdsOf(listing) {
    const arr = Array.isArray(listing) ? listing : listing && Array.isArray(listing.scenes) ? listing.scenes : [];
    return arr.map((s) => (typeof s === 'string' ? s : s && (s.scene_id ?? s.id))).filter((s) => s != null).map(String);
  }

  function docOf(body, id) {  // GET /scenes/{id}: {scene_id, revision, scene: doc} (or the document itself)
    let doc, revision = null;
    if (body && Array.isArray(body.objects)) { doc = body; revision = body.revision ?? null; }
    else {
      doc = (body && (body.scene || body.document || body.doc)) || { objects: [] };
      revision = body ? (body.revision ?? doc.revision ?? null) : null;
    }
    if (doc.scene_id == null) doc = { ...doc, scene_id: (body && body.scene_id) ?? id };
    return { doc, revision };
  }

  function served(app, api) {
    const pick = $('#scene-pick'), form = $('#ask'), input = $('#utterance'), engine = $('#engine'), pose = $('#pose'), msg = $('#served-msg');
    let sceneId = null, lastUtterance = null, timer = null, busy = false;
    const say = (text, bad) => { msg.textContent = text || ''; msg.className = bad ? 'error' : 'muted'; app.error = bad ? text : null; };

    async function ask(utterance) {
      if (!sceneId) return;
      const body = { utterance };
      if (engine.value) body.engine = engine.value;
      const p = pose.value.trim();
      let start = null;
      if (p) {
        const xs = p.split(/[\s,]+/).map(Number);
        if (xs.length < 2 || xs.some((x) => !Number.isFinite(x))) { say('robot pose must be "x, y" or "x, y, yaw"', true); return; }
        start = { x: xs[0], y: xs[1] };
        if (xs.length > 2) start.yaw = xs[2];
        body.robot_pose = start;
      }
      say('grounding …');
      try {
        const r = await getJSON(`${api}/scenes/${encodeURIComponent(sceneId)}/ground`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
        if (start) r.robot_pose = start;
        lastUtterance = utterance;
        app.setAnswers([r]);
        say('');
      } catch (e) { say(String(e.message || e), true); }
    }

    async function load(id) {
      sceneId = id;
      try {
        const { doc, revision } = docOf(await getJSON(`${api}/scenes/${encodeURIComponent(id)}`), id);
        app.current = -1; app.answers = []; lastUtterance = null;
        app.setScene(doc, revision);
        app.setAnswers([]);
        app.ready = false;
        app.markReady();
        say('');
      } catch (e) { say(String(e.message || e), true); }
    }

    async function poll() {
      if (!sceneId || busy) return;
      busy = true;
      try {
        const { doc, revision } = docOf(await getJSON(`${api}/scenes/${encodeURIComponent(sceneId)}`), sceneId);
        if (revision !== app.revision) {
          app.setScene(doc, revision, true);
          if (lastUtterance) await ask(lastUtterance); else app.markReady();
        }
      } catch (e) { say(String(e.message || e), true); }
      busy = false;
    }

    pick.addEventListener('change', () => load(pick.value));
    form.addEventListener('submit', (e) => { e.preventDefault(); const u = input.value.trim(); if (u) ask(u); });
    (async () => {
      try {
        const ids = sceneIdsOf(await getJSON(`${api}/scenes`));
        pick.innerHTML = ids.map((s) => `<option value="${esc(s)}">${esc(s)}</option>`).join('');
        if (!ids.length) { say('the service holds no scenes yet (PUT /scenes/{id} adds one)', true); return; }
        const want = /(?:^|[#&])scene=([^&]+)/.exec(location.hash);
        const first = want && ids.includes(decodeURIComponent(want[1])) ? decodeURIComponent(want[1]) : ids[0];
        pick.value = first;
        await load(first);
      } catch (e) { say(String(e.message || e), true); }
      timer = setInterval(poll, Number(app.data.poll_ms) || 2000);
    })();
    return { ask, load, poll, stop: () => clearInterval(timer) };
  }

  // ------------------------------------------------------------------------------------ start
  function start() {
    const el = document.getElementById('sort3d-data');
    let data = {};
    try { data = el ? JSON.parse(el.textContent) : {}; } catch (e) { data = { error: 'the embedded data is not valid JSON' }; }
    const app = new App(data);
    const api = {
      state: () => app.state(),
      showAnswer: (k) => app.showAnswer(k),
      selectStep: (k) => app.selectStep(k),
      project: (p) => app.view.project(p),
      box: (id) => { const b = app.view.byId.get(id); return b ? { id: b.id, label: b.label, center: b.c.slice(), size: b.s.slice(), heading: b.h } : null; },
      renderNow: () => app.view.renderNow(),
      colors: () => ({ ...COLOR }),
      app,
    };
    window.sort3dView = api;
    if (data.mode === 'served') {
      document.body.classList.add('served');
      api.served = served(app, data.api || '');
      api.ask = (u) => api.served.ask(u);
    } else {
      if (data.scene) app.setScene(data.scene, data.revision ?? null);
      app.setAnswers(data.answers || []);
      app.applyHash();
      if (!data.answers || !data.answers.length) app.markReady();
    }
  }

  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', start); else start();
})();
