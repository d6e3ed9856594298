// The mark-up page's 3D view (WebGL 2, no library): one frame's scan model shaded in its own
// colours, the landmarks as markers on top, the conformed generic mesh as a wireframe on demand,
// an orbit camera (rotate, pan, zoom), and a second render of the model's world positions into a
// float buffer, from which a pixel under the mouse gives the exact point of the surface there.

const MESH_VS = `#version 300 es
uniform mat4 uViewProj;
in vec3 aPos; in vec3 aNormal; in vec3 aColour;
out vec3 vNormal; out vec3 vColour; out vec3 vPos;
void main() { vNormal = aNormal; vColour = aColour; vPos = aPos; gl_Position = uViewProj * vec4(aPos, 1.0); }`;

const MESH_FS = `#version 300 es
precision highp float;
uniform vec3 uEye;
in vec3 vNormal; in vec3 vColour; in vec3 vPos;
out vec4 outColour;
void main() {
  vec3 l = normalize(uEye - vPos);
  float d = abs(dot(normalize(vNormal), l));
  outColour = vec4(vColour * (0.3 + 0.7 * d), 1.0);
}`;

const PICK_FS = `#version 300 es
precision highp float;
in vec3 vNormal; in vec3 vColour; in vec3 vPos;
out vec4 outPos;
void main() { outPos = vec4(vPos, 1.0); }`;

const FLAT_VS = `#version 300 es
uniform mat4 uViewProj;
in vec3 aPos; in vec4 aColour; in float aSize;
out vec4 vColour;
void main() { vColour = aColour; gl_PointSize = aSize; gl_Position = uViewProj * vec4(aPos, 1.0); }`;

const LINE_FS = `#version 300 es
precision highp float;
in vec4 vColour;
out vec4 outColour;
void main() { outColour = vColour; }`;

const POINT_FS = `#version 300 es
precision highp float;
in vec4 vColour;
out vec4 outColour;
void main() {
  vec2 c = gl_PointCoord * 2.0 - 1.0;
  float r = dot(c, c);
  if (r > 1.0) discard;
  outColour = r > 0.55 ? vec4(0.05, 0.05, 0.05, 1.0) : vColour;
}`;

function compile(gl, vs, fs) {
  const prog = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const sh = gl.createShader(type);
    gl.shaderSource(sh, src);
    gl.compileShader(sh);
    if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(sh));
    gl.attachShader(prog, sh);
  }
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
  return prog;
}

// ---------------------------------------------------------------- small vector and matrix kit

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; };

function lookAt(eye, target, up) {  // column-major view matrix
  const z = norm(sub(eye, target)), x = norm(cross(up, z)), y = cross(z, x);
  return new Float32Array([x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
    -dot(x, eye), -dot(y, eye), -dot(z, eye), 1]);
}

function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
  return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
}

function multiply(a, b) {  // a * b, column-major
  const out = new Float32Array(16);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
    let s = 0;
    for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
    out[c * 4 + r] = s;
  }
  return out;
}

// ---------------------------------------------------------------- the view

export class Viewer {
  constructor(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext('webgl2', { antialias: false });
    if (!gl) throw new Error('this browser has no WebGL 2: the mark-up page needs it');
    if (!gl.getExtension('EXT_color_buffer_float')) throw new Error('this browser cannot render to float buffers (EXT_color_buffer_float)');
    this.gl = gl;
    this.meshProg = compile(gl, MESH_VS, MESH_FS);
    this.pickProg = compile(gl, MESH_VS, PICK_FS);
    this.lineProg = compile(gl, FLAT_VS, LINE_FS);
    this.pointProg = compile(gl, FLAT_VS, POINT_FS);
    this.model = null;      // {vao, count, centre, radius}
    this.generic = null;    // {vao, count}
    this.showGeneric = false;
    this.points = null;     // {vao, count}
    this.camera = null;     // {target, dist, yaw, pitch, front, up, right}
    this.pick = { fb: null, width: 0, height: 0, dirty: true };
    this.fovy = 30 * Math.PI / 180;
  }

  // ------------------------------------------------------------ data

  setModel(buffer) {
    const gl = this.gl;
    const head = new DataView(buffer, 0, 12);
    if (head.getUint32(0, true) !== 0x4d534344) throw new Error('not a model (DCSM) buffer');
    const nv = head.getUint32(4, true), nf = head.getUint32(8, true);
    let off = 12;
    const pos = new Float32Array(buffer, off, nv * 3); off += nv * 12;
    const nrm = new Float32Array(buffer, off, nv * 3); off += nv * 12;
    const rgb = new Uint8Array(buffer, off, nv * 3); off += nv * 3 + ((4 - (nv * 3) % 4) % 4);
    const faces = new Uint32Array(buffer, off, nf * 3);
    if (this.model) this.dropVao(this.model);
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const buffers = [this.attribute(this.meshProg, 'aPos', pos, 3, gl.FLOAT, false),
      this.attribute(this.meshProg, 'aNormal', nrm, 3, gl.FLOAT, false),
      this.attribute(this.meshProg, 'aColour', rgb, 3, gl.UNSIGNED_BYTE, true)];
    const ebo = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ebo);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, faces, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    buffers.push(ebo);
    const { centre, radius, front } = this.extent(pos, nrm);
    this.model = { vao, buffers, count: nf * 3, centre, radius, vertices: nv };
    if (!this.camera && nv) this.frameView(front);
    this.pick.dirty = true;
  }

  setGeneric(buffer) {
    const gl = this.gl;
    const head = new DataView(buffer, 0, 12);
    if (head.getUint32(0, true) !== 0x47534344) throw new Error('not a generic mesh (DCSG) buffer');
    const nv = head.getUint32(4, true), ne = head.getUint32(8, true);
    const pos = new Float32Array(buffer, 12, nv * 3);
    const edges = new Uint32Array(buffer, 12 + nv * 12, ne * 2);
    if (this.generic) this.dropVao(this.generic);
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const buffers = [this.attribute(this.lineProg, 'aPos', pos, 3, gl.FLOAT, false)];
    const ebo = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ebo);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, edges, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    buffers.push(ebo);
    this.generic = { vao, buffers, count: ne * 2 };
  }

  // markers: [{xyz: [x, y, z], colour: [r, g, b, a], size: px}]
  setMarkers(markers) {
    const gl = this.gl;
    if (this.points) this.dropVao(this.points);
    const n = markers.length;
    const pos = new Float32Array(n * 3), col = new Float32Array(n * 4), size = new Float32Array(n);
    markers.forEach((m, i) => { pos.set(m.xyz, i * 3); col.set(m.colour, i * 4); size[i] = m.size * (window.devicePixelRatio || 1); });
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const buffers = [this.attribute(this.pointProg, 'aPos', pos, 3, gl.FLOAT, false),
      this.attribute(this.pointProg, 'aColour', col, 4, gl.FLOAT, false),
      this.attribute(this.pointProg, 'aSize', size, 1, gl.FLOAT, false)];
    gl.bindVertexArray(null);
    this.points = { vao, buffers, count: n };
  }

  attribute(prog, name, data, size, type, normalised) {
    const gl = this.gl;
    const buf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    const loc = gl.getAttribLocation(prog, name);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, size, type, normalised, 0, 0);
    return buf;
  }

  dropVao(thing) {
    for (const b of thing.buffers) this.gl.deleteBuffer(b);
    this.gl.deleteVertexArray(thing.vao);
  }

  extent(pos, nrm) {
    const n = pos.length / 3;
    if (!n) return { centre: [0, 0, 0], radius: 100, front: [0, 0, 1] };
    let c = [0, 0, 0], f = [0, 0, 0];
    for (let i = 0; i < n; i++) {
      c[0] += pos[3 * i]; c[1] += pos[3 * i + 1]; c[2] += pos[3 * i + 2];
      f[0] += nrm[3 * i]; f[1] += nrm[3 * i + 1]; f[2] += nrm[3 * i + 2];
    }
    c = scale(c, 1 / n);
    let r = 0;
    for (let i = 0; i < n; i++) r = Math.max(r, Math.hypot(pos[3 * i] - c[0], pos[3 * i + 1] - c[1], pos[3 * i + 2] - c[2]));
    return { centre: c, radius: r || 100, front: norm(f) };
  }

  // ------------------------------------------------------------ camera

  frameView(front) {
    const m = this.model;
    front = front || (this.camera ? this.camera.front : [0, 0, 1]);
    let up = Math.abs(front[1]) > 0.9 ? [0, 0, 1] : [0, 1, 0];
    const right = norm(cross(up, front));
    up = cross(front, right);
    this.camera = { target: m.centre.slice(), dist: m.radius / Math.tan(this.fovy / 2) * 1.1, yaw: 0, pitch: 0, front, up, right };
    this.pick.dirty = true;
  }

  eye() {
    const c = this.camera;
    const cp = Math.cos(c.pitch), sp = Math.sin(c.pitch), cy = Math.cos(c.yaw), sy = Math.sin(c.yaw);
    const dir = add(add(scale(c.front, cp * cy), scale(c.right, cp * sy)), scale(c.up, sp));
    return add(c.target, scale(dir, c.dist));
  }

  viewUp() {  // the camera's up, tilted with the pitch
    const c = this.camera;
    const cp = Math.cos(c.pitch), sp = Math.sin(c.pitch), cy = Math.cos(c.yaw), sy = Math.sin(c.yaw);
    return add(add(scale(c.front, -sp * cy), scale(c.right, -sp * sy)), scale(c.up, cp));
  }

  viewProj() {
    const eye = this.eye();
    const r = this.model ? this.model.radius : 100;
    const near = Math.max(this.camera.dist - 2 * r, r * 0.02), far = this.camera.dist + 2 * r;
    const aspect = this.canvas.width / Math.max(this.canvas.height, 1);
    return multiply(perspective(this.fovy, aspect, near, far), lookAt(eye, this.camera.target, this.viewUp()));
  }

  rotate(dx, dy) {
    const c = this.camera;
    c.yaw -= dx * 0.008;
    c.pitch = Math.max(-1.5, Math.min(1.5, c.pitch + dy * 0.008));
    this.pick.dirty = true;
  }

  pan(dx, dy) {
    const c = this.camera;
    const perPixel = 2 * c.dist * Math.tan(this.fovy / 2) / Math.max(this.canvas.clientHeight, 1);
    const eye = this.eye(), up = this.viewUp();
    const right = norm(cross(sub(c.target, eye), up));
    c.target = add(c.target, add(scale(right, -dx * perPixel), scale(up, dy * perPixel)));
    this.pick.dirty = true;
  }

  zoom(amount) {
    this.camera.dist *= Math.exp(amount * 0.0015);
    this.pick.dirty = true;
  }

  // ------------------------------------------------------------ drawing

  resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(this.canvas.clientWidth * dpr)), h = Math.max(1, Math.round(this.canvas.clientHeight * dpr));
    if (this.canvas.width !== w || this.canvas.height !== h) {
      this.canvas.width = w; this.canvas.height = h;
      this.pick.dirty = true;
    }
  }

  drawModel(prog, vp) {
    const gl = this.gl;
    gl.useProgram(prog);
    gl.uniformMatrix4fv(gl.getUniformLocation(prog, 'uViewProj'), false, vp);
    const eyeLoc = gl.getUniformLocation(prog, 'uEye');
    if (eyeLoc) gl.uniform3fv(eyeLoc, this.eye());
    gl.bindVertexArray(this.model.vao);
    gl.drawElements(gl.TRIANGLES, this.model.count, gl.UNSIGNED_INT, 0);
  }

  render() {
    const gl = this.gl;
    this.resize();
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.clearColor(0.16, 0.17, 0.19, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    if (!this.model || !this.camera) return;
    const vp = this.viewProj();
    gl.enable(gl.DEPTH_TEST);
    gl.enable(gl.POLYGON_OFFSET_FILL);
    gl.polygonOffset(1, 1);
    this.drawModel(this.meshProg, vp);
    gl.disable(gl.POLYGON_OFFSET_FILL);
    if (this.showGeneric && this.generic) {
      gl.enable(gl.BLEND);
      gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
      gl.useProgram(this.lineProg);
      gl.uniformMatrix4fv(gl.getUniformLocation(this.lineProg, 'uViewProj'), false, vp);
      gl.bindVertexArray(this.generic.vao);
      gl.vertexAttrib4f(gl.getAttribLocation(this.lineProg, 'aColour'), 0.2, 0.85, 1.0, 0.55);
      gl.vertexAttrib1f(gl.getAttribLocation(this.lineProg, 'aSize'), 1.0);
      gl.drawElements(gl.LINES, this.generic.count, gl.UNSIGNED_INT, 0);
      gl.disable(gl.BLEND);
    }
    if (this.points && this.points.count) {
      gl.disable(gl.DEPTH_TEST);  // markers are drawn only where visible (the page asks visible())
      gl.useProgram(this.pointProg);
      gl.uniformMatrix4fv(gl.getUniformLocation(this.pointProg, 'uViewProj'), false, vp);
      gl.bindVertexArray(this.points.vao);
      gl.drawArrays(gl.POINTS, 0, this.points.count);
    }
    gl.bindVertexArray(null);
  }

  // ------------------------------------------------------------ picking

  renderPick() {
    const gl = this.gl, p = this.pick;
    const w = this.canvas.width, h = this.canvas.height;
    if (!p.fb || p.width !== w || p.height !== h) {
      if (p.fb) { gl.deleteFramebuffer(p.fb); gl.deleteTexture(p.tex); gl.deleteRenderbuffer(p.depth); }
      p.tex = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D, p.tex);
      gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA32F, w, h);
      p.depth = gl.createRenderbuffer();
      gl.bindRenderbuffer(gl.RENDERBUFFER, p.depth);
      gl.renderbufferStorage(gl.RENDERBUFFER, gl.DEPTH_COMPONENT24, w, h);
      p.fb = gl.createFramebuffer();
      gl.bindFramebuffer(gl.FRAMEBUFFER, p.fb);
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, p.tex, 0);
      gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.RENDERBUFFER, p.depth);
      p.width = w; p.height = h;
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, p.fb);
    gl.viewport(0, 0, w, h);
    gl.clearBufferfv(gl.COLOR, 0, new Float32Array([0, 0, 0, 0]));
    gl.clear(gl.DEPTH_BUFFER_BIT);
    if (this.model && this.camera) {
      gl.enable(gl.DEPTH_TEST);
      this.drawModel(this.pickProg, this.viewProj());
      gl.bindVertexArray(null);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    p.region = null;
    p.dirty = false;
  }

  // the surface point [x, y, z] under a point of the page, or null where the model is not there
  pickAt(clientX, clientY) {
    if (!this.model) return null;
    if (this.pick.dirty) this.renderPick();
    const rect = this.canvas.getBoundingClientRect();
    const sx = this.canvas.width / rect.width, sy = this.canvas.height / rect.height;
    const x = Math.floor((clientX - rect.left) * sx), y = Math.floor((rect.bottom - clientY) * sy);
    if (x < 0 || y < 0 || x >= this.canvas.width || y >= this.canvas.height) return null;
    const r = this.pick.region;
    let d, i;
    if (r && x >= r.x && y >= r.y && x < r.x + r.w && y < r.y + r.h) {
      d = r.data; i = ((y - r.y) * r.w + (x - r.x)) * 4;
    } else {  // one pixel read: a stall of the GPU, fine once per mouse move
      d = new Float32Array(4); i = 0;
      this.gl.bindFramebuffer(this.gl.FRAMEBUFFER, this.pick.fb);
      this.gl.readPixels(x, y, 1, 1, this.gl.RGBA, this.gl.FLOAT, d);
      this.gl.bindFramebuffer(this.gl.FRAMEBUFFER, null);
    }
    return d[i + 3] > 0.5 ? [d[i], d[i + 1], d[i + 2]] : null;
  }

  // read the pick buffer once round where these points land, so visible() on each is cheap
  // (a whole-buffer read of floats is slow on software GL, a read per point stalls each time)
  prepare(points) {
    if (!this.model) return;
    if (this.pick.dirty) this.renderPick();
    const rect = this.canvas.getBoundingClientRect();
    const sx = this.canvas.width / rect.width, sy = this.canvas.height / rect.height;
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (const p of points) {
      const s = this.screenOf(p);
      if (!s) continue;
      const x = (s.x - rect.left) * sx, y = (rect.bottom - s.y) * sy;
      x0 = Math.min(x0, x); y0 = Math.min(y0, y); x1 = Math.max(x1, x); y1 = Math.max(y1, y);
    }
    x0 = Math.max(0, Math.floor(x0) - 2); y0 = Math.max(0, Math.floor(y0) - 2);
    x1 = Math.min(this.canvas.width, Math.ceil(x1) + 3); y1 = Math.min(this.canvas.height, Math.ceil(y1) + 3);
    if (x1 <= x0 || y1 <= y0) return;
    const r = { x: x0, y: y0, w: x1 - x0, h: y1 - y0 };
    r.data = new Float32Array(r.w * r.h * 4);
    const gl = this.gl;
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.pick.fb);
    gl.readPixels(r.x, r.y, r.w, r.h, gl.RGBA, gl.FLOAT, r.data);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.pick.region = r;
  }

  // where a 3D point lands on the page: {x, y} in client pixels, or null behind the camera
  screenOf(xyz) {
    const m = this.viewProj();
    const cx = m[0] * xyz[0] + m[4] * xyz[1] + m[8] * xyz[2] + m[12];
    const cy = m[1] * xyz[0] + m[5] * xyz[1] + m[9] * xyz[2] + m[13];
    const cw = m[3] * xyz[0] + m[7] * xyz[1] + m[11] * xyz[2] + m[15];
    if (cw <= 0) return null;
    const rect = this.canvas.getBoundingClientRect();
    return { x: rect.left + (cx / cw + 1) / 2 * rect.width, y: rect.top + (1 - cy / cw) / 2 * rect.height };
  }

  // a point is visible where the surface seen at its pixel is the point itself (within tol mm)
  visible(xyz, tol = 3) {
    const s = this.screenOf(xyz);
    if (!s) return false;
    const hit = this.pickAt(s.x, s.y);
    return hit !== null && Math.hypot(hit[0] - xyz[0], hit[1] - xyz[1], hit[2] - xyz[2]) <= tol;
  }
}
