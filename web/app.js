// The page at `/`: a recording in, the figure gesturing in sync with it out.
//
// Choosing (or dropping, or recording) a recording sends it to POST /v1/gestures twice — once for
// the Schedule JSON (the timeline) and once for the animation — and plays the audio; every frame
// poses the figure at the audio's current time, so picture and sound cannot drift apart.
//
// The animation is the BVH on a stick figure. When the service offers GLB (the skinned mannequin,
// `format=glb` in its openapi.yaml), the page asks for that instead and shows the mannequin:
// `FIGURE_LOADERS` is the one place that knows the difference.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { BVHLoader } from 'three/addons/loaders/BVHLoader.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const $ = (id) => document.getElementById(id);

const state = {
  file: null,
  schedule: null,
  animation: null, // {format, bytes} as the service sent it
  figure: null,
  mixer: null,
  supportsGlb: false,
  supportsLabels: false,
  busy: false,
};

// ---------------------------------------------------------------------------------------------
// The service

function serviceUrl(path) {
  const base = $('base').value.trim() || new URL('.', location.href).href;
  return new URL(path, base.endsWith('/') ? base : `${base}/`);
}

function authHeaders() {
  const token = $('token').value.trim();
  return token ? { Authorization: `Bearer ${token}` } : {};
}

/** What the service can do, read from its contract (open without a token). */
async function discover() {
  try {
    const response = await fetch(serviceUrl('openapi.yaml'));
    if (!response.ok) return;
    const contract = await response.text();
    // The format enum of POST /v1/gestures and its query parameters are the contract: a service
    // that lists `glb` serves the mannequin, one with a `labels` parameter takes gesture labels.
    state.supportsGlb = /enum:\s*\[[^\]]*\bglb\b/.test(contract);
    state.supportsLabels = /name:\s*labels\b/.test(contract);
  } catch {
    // An unreachable service is reported when a recording is sent.
  }
  $('labels-control').hidden = !state.supportsLabels;
  $('download-glb').title = state.supportsGlb ? '' : 'this service does not serve GLB yet';
}

function query(format) {
  const q = new URLSearchParams({ format });
  q.set('peak_min_distance_s', $('peak_min_distance_s').value);
  for (const scale of document.querySelectorAll('input.scale')) {
    if (Number(scale.value) !== 1) q.set(scale.id, scale.value);
  }
  if ($('seed').value.trim() !== '') q.set('seed', $('seed').value.trim());
  if (state.supportsLabels && $('labels').value.trim() !== '') q.set('labels', $('labels').value.trim());
  return q;
}

/** POST the recording; the service recognises the format from the bytes themselves. */
async function generate(file, format) {
  const response = await fetch(serviceUrl(`v1/gestures?${query(format)}`), {
    method: 'POST',
    headers: { 'Content-Type': 'application/octet-stream', ...authHeaders() },
    body: file,
  });
  if (!response.ok) {
    let message = `${response.status} ${response.statusText}`;
    try {
      const { error } = await response.json();
      message = `${error.code}: ${error.message}`;
    } catch {
      // Not the service's error envelope (a proxy's page, say): the status line has to do.
    }
    throw new Error(message);
  }
  return format === 'json' ? response.json() : response.arrayBuffer();
}

// ---------------------------------------------------------------------------------------------
// The scene

const view = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xdfe4ea);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8d8d8d, 2.5));
const sun = new THREE.DirectionalLight(0xffffff, 2);
sun.position.set(1, 3, 2);
scene.add(sun);
const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 10000);
camera.position.set(0, 1.2, 4);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 1, 0);
let floor = null;

function resize() {
  const { clientWidth: w, clientHeight: h } = view;
  renderer.setSize(w, h);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  drawTimeline();
}
window.addEventListener('resize', resize);

/** Bones as capsules between joints, a sphere for the head: enough to read a gesture. */
class StickFigure {
  constructor(skeleton) {
    this.object = new THREE.Group();
    this.pairs = [];
    this.skeleton = skeleton;
    const material = new THREE.MeshStandardMaterial({ color: 0x3b5b8c, roughness: 0.6 });
    this.unitStick = new THREE.CylinderGeometry(1, 1, 1, 10);
    for (const bone of skeleton.bones) {
      if (!(bone.parent && bone.parent.isBone)) continue;
      const mesh = new THREE.Mesh(this.unitStick, material);
      this.object.add(mesh);
      this.pairs.push({ from: bone.parent, to: bone, mesh });
    }
    this.head = skeleton.bones.find((b) => /head/i.test(b.name) && !/end/i.test(b.name));
    this.headMesh = new THREE.Mesh(new THREE.SphereGeometry(1, 20, 14), material);
    this.object.add(this.headMesh);
    this.a = new THREE.Vector3();
    this.b = new THREE.Vector3();
    this.direction = new THREE.Vector3();
    this.up = new THREE.Vector3(0, 1, 0);
    this.radius = 1;
  }

  /** Thickness from the figure's height, once it stands in its first pose. */
  setHeight(height) {
    this.radius = height * 0.012;
    this.headMesh.scale.setScalar(height * 0.055);
  }

  update() {
    for (const { from, to, mesh } of this.pairs) {
      from.getWorldPosition(this.a);
      to.getWorldPosition(this.b);
      this.direction.subVectors(this.b, this.a);
      const length = this.direction.length();
      mesh.visible = length > 1e-6;
      if (!mesh.visible) continue;
      mesh.position.addVectors(this.a, this.b).multiplyScalar(0.5);
      mesh.quaternion.setFromUnitVectors(this.up, this.direction.divideScalar(length));
      mesh.scale.set(this.radius, length, this.radius);
    }
    if (this.head) this.head.getWorldPosition(this.headMesh.position);
  }
}

/** How each animation format becomes {object, root, clip, update}: the only format-specific code. */
const FIGURE_LOADERS = {
  async bvh(bytes) {
    const { skeleton, clip } = new BVHLoader().parse(new TextDecoder().decode(bytes));
    const object = new THREE.Group();
    const root = skeleton.bones[0];
    object.add(root);
    const sticks = new StickFigure(skeleton);
    object.add(sticks.object);
    return { object, root, clip, update: () => sticks.update(), setHeight: (h) => sticks.setHeight(h) };
  },
  async glb(bytes) {
    const gltf = await new GLTFLoader().parseAsync(bytes, '');
    return { object: gltf.scene, root: gltf.scene, clip: gltf.animations[0], update() {}, setHeight() {} };
  },
};

async function showFigure(format, bytes) {
  if (state.figure) scene.remove(state.figure.object);
  const figure = await FIGURE_LOADERS[format](bytes);
  scene.add(figure.object);
  state.figure = figure;
  state.mixer = new THREE.AnimationMixer(figure.root);
  if (figure.clip) {
    const action = state.mixer.clipAction(figure.clip);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
    action.play();
  }
  poseAt(0);
  frameFigure();
}

/** Camera and floor fitted to the figure standing in its first pose. */
function frameFigure() {
  figureBox.setFromObject(state.figure.object);
  const size = figureBox.getSize(new THREE.Vector3());
  const center = figureBox.getCenter(new THREE.Vector3());
  const height = Math.max(size.y, size.x, size.z, 1e-3);
  state.figure.setHeight(height);
  poseAt(0);
  controls.target.copy(center);
  camera.position.set(center.x, center.y + 0.1 * height, center.z + 2.4 * height);
  camera.near = height / 100;
  camera.far = height * 100;
  camera.updateProjectionMatrix();
  controls.update();
  if (floor) scene.remove(floor);
  floor = new THREE.GridHelper(height * 4, 16, 0x9aa4b2, 0xc3cad4);
  floor.position.set(center.x, figureBox.min.y, center.z);
  scene.add(floor);
}
const figureBox = new THREE.Box3();

function poseAt(timeS) {
  if (!state.mixer) return;
  state.mixer.setTime(timeS);
  state.figure.object.updateMatrixWorld(true);
  state.figure.update();
}

renderer.setAnimationLoop(() => {
  const audio = $('audio');
  if (state.mixer) poseAt(audio.currentTime);
  $('clock').textContent = `${audio.currentTime.toFixed(2)} s`;
  drawPlayhead(audio.currentTime);
  controls.update();
  renderer.render(scene, camera);
});

// ---------------------------------------------------------------------------------------------
// The timeline: preparation, stroke and retraction of every gesture, its pitch peak and label

const timeline = $('timeline');
const PHASE_COLOURS = { preparation: '#9db8e0', stroke: '#2a5db0', retraction: '#c9d6ea' };
let timelineImage = null;

function timelineScale() {
  const duration = state.schedule ? state.schedule.audio.duration_s : 1;
  return (timeS) => (timeS / duration) * timeline.width;
}

function drawTimeline() {
  const ratio = window.devicePixelRatio || 1;
  timeline.width = Math.max(1, Math.round(timeline.clientWidth * ratio));
  timeline.height = Math.round(96 * ratio);
  const g = timeline.getContext('2d');
  g.setTransform(1, 0, 0, 1, 0, 0);
  g.clearRect(0, 0, timeline.width, timeline.height);
  if (!state.schedule) {
    timelineImage = null;
    return;
  }
  const x = timelineScale();
  const duration = state.schedule.audio.duration_s;
  g.font = `${11 * ratio}px system-ui, sans-serif`;
  g.fillStyle = '#6b7686';
  for (let s = 0; s <= duration; s += 1) {
    g.fillRect(x(s), timeline.height - 14 * ratio, 1, 4 * ratio);
    g.fillText(`${s}`, x(s) + 2 * ratio, timeline.height - 2 * ratio);
  }
  const top = 26 * ratio;
  const bar = 30 * ratio;
  for (const gesture of state.schedule.gestures) {
    for (const phase of ['preparation', 'stroke', 'retraction']) {
      const span = gesture[phase];
      if (!span) continue;
      g.fillStyle = PHASE_COLOURS[phase];
      g.fillRect(x(span.start_s), top, Math.max(1, x(span.end_s) - x(span.start_s)), bar);
    }
    g.fillStyle = '#d9480f';
    g.fillRect(x(gesture.pitch_peak_s) - ratio, top - 6 * ratio, 2 * ratio, bar + 12 * ratio);
    const label = gesture.label ?? gesture.match?.label ?? `#${gesture.match?.gesture_id ?? gesture.index}`;
    g.fillStyle = '#1d2430';
    g.fillText(label, x(gesture.stroke.start_s), top - 8 * ratio);
  }
  timelineImage = g.getImageData(0, 0, timeline.width, timeline.height);
}

function drawPlayhead(timeS) {
  if (!timelineImage) return;
  const g = timeline.getContext('2d');
  g.putImageData(timelineImage, 0, 0);
  g.fillStyle = '#111';
  g.fillRect(timelineScale()(timeS), 0, 2, timeline.height);
}

timeline.addEventListener('click', (event) => {
  if (!state.schedule) return;
  const fraction = event.offsetX / timeline.clientWidth;
  $('audio').currentTime = fraction * state.schedule.audio.duration_s;
});

// ---------------------------------------------------------------------------------------------
// Input: the one file input (also the drop target's), the microphone, the settings

function setStatus(text, kind = 'ok') {
  $('status').textContent = text;
  $('status').className = kind === 'error' ? 'error' : '';
}

async function start(file) {
  if (state.busy) return;
  state.busy = true;
  state.file = file;
  document.body.dataset.state = 'working';
  setStatus(`Generating gestures for ${file.name}…`);
  const audio = $('audio');
  audio.pause();
  for (const id of ['play', 'regenerate', 'download-glb', 'download-bvh', 'download-json']) $(id).disabled = true;
  try {
    const format = state.supportsGlb ? 'glb' : 'bvh';
    const [schedule, animation] = await Promise.all([generate(file, 'json'), generate(file, format)]);
    state.schedule = schedule;
    state.animation = { format, bytes: animation };
    await showFigure(format, animation);
    drawTimeline();
    if (audio.src) URL.revokeObjectURL(audio.src);
    audio.src = URL.createObjectURL(file);
    audio.currentTime = 0;
    const warnings = schedule.warnings.length ? `; ${schedule.warnings.map((w) => w.message).join('; ')}` : '';
    setStatus(`${schedule.gestures.length} gestures over ${schedule.audio.duration_s.toFixed(2)} s${warnings}`);
    document.body.dataset.state = 'ready';
    $('play').disabled = false;
    $('regenerate').disabled = false;
    $('download-bvh').disabled = false;
    $('download-glb').disabled = !state.supportsGlb;
    $('download-json').disabled = false;
    // Choosing the file was the user's gesture, so the browser lets the audio start.
    await audio.play().catch(() => setStatus(`${$('status').textContent} — press Play`));
  } catch (error) {
    document.body.dataset.state = 'error';
    setStatus(error.message, 'error');
  } finally {
    state.busy = false;
  }
}

$('audio-file').addEventListener('change', (event) => {
  const [file] = event.target.files;
  if (file) start(file);
});

const drop = $('drop');
drop.addEventListener('dragover', (event) => {
  event.preventDefault();
  drop.classList.add('over');
});
drop.addEventListener('dragleave', () => drop.classList.remove('over'));
drop.addEventListener('drop', (event) => {
  event.preventDefault();
  drop.classList.remove('over');
  const [file] = event.dataTransfer.files;
  if (file) start(file);
});

$('regenerate').addEventListener('click', () => state.file && start(state.file));

for (const input of document.querySelectorAll('fieldset input[type=range]')) {
  const output = input.parentElement.querySelector('output');
  const show = () => { output.textContent = Number(input.value).toFixed(2); };
  input.addEventListener('input', show);
  show();
}

$('play').addEventListener('click', () => {
  const audio = $('audio');
  if (audio.paused) audio.play(); else audio.pause();
});
$('audio').addEventListener('play', () => { $('play').textContent = '❚❚ Pause'; });
$('audio').addEventListener('pause', () => { $('play').textContent = '▶ Play'; });

// Browsers record compressed WebM/Ogg Opus, which the service does not decode: the recording is
// decoded here and sent as 16-bit WAV.
let recorder = null;
$('record').addEventListener('click', async () => {
  if (recorder) {
    recorder.stop();
    return;
  }
  let stream;
  try {
    stream = await navigator.mediaDevices.getUserMedia({ audio: true });
  } catch (error) {
    setStatus(`The microphone is not available: ${error.message}`, 'error');
    return;
  }
  const chunks = [];
  recorder = new MediaRecorder(stream);
  recorder.addEventListener('dataavailable', (event) => chunks.push(event.data));
  recorder.addEventListener('stop', async () => {
    stream.getTracks().forEach((track) => track.stop());
    recorder = null;
    $('record').textContent = '● Record from the microphone';
    try {
      const wav = await toWav(new Blob(chunks, { type: chunks[0]?.type }));
      start(new File([wav], 'microphone.wav', { type: 'audio/wav' }));
    } catch (error) {
      setStatus(`The recording could not be decoded: ${error.message}`, 'error');
    }
  });
  recorder.start();
  $('record').textContent = '■ Stop recording';
  setStatus('Recording… press Stop when done.');
});

/** Any audio the browser decodes → mono 16-bit PCM WAV at its own rate. */
async function toWav(blob) {
  const context = new AudioContext();
  const decoded = await context.decodeAudioData(await blob.arrayBuffer());
  await context.close();
  const frames = decoded.length;
  const channels = Array.from({ length: decoded.numberOfChannels }, (_, c) => decoded.getChannelData(c));
  const bytes = new DataView(new ArrayBuffer(44 + 2 * frames));
  const text = (at, s) => [...s].forEach((ch, i) => bytes.setUint8(at + i, ch.charCodeAt(0)));
  text(0, 'RIFF');
  bytes.setUint32(4, 36 + 2 * frames, true);
  text(8, 'WAVEfmt ');
  bytes.setUint32(16, 16, true);
  bytes.setUint16(20, 1, true); // PCM
  bytes.setUint16(22, 1, true); // mono
  bytes.setUint32(24, decoded.sampleRate, true);
  bytes.setUint32(28, 2 * decoded.sampleRate, true);
  bytes.setUint16(32, 2, true);
  bytes.setUint16(34, 16, true);
  text(36, 'data');
  bytes.setUint32(40, 2 * frames, true);
  for (let i = 0; i < frames; i++) {
    let sum = 0;
    for (const channel of channels) sum += channel[i];
    const sample = Math.max(-1, Math.min(1, sum / channels.length));
    bytes.setInt16(44 + 2 * i, Math.round(sample * 32767), true);
  }
  return bytes.buffer;
}

// ---------------------------------------------------------------------------------------------
// Downloads

function save(bytes, type, extension) {
  const name = `${(state.file?.name ?? 'speech').replace(/\.[^.]*$/, '')}.${extension}`;
  const link = document.createElement('a');
  link.href = URL.createObjectURL(new Blob([bytes], { type }));
  link.download = name;
  link.click();
  setTimeout(() => URL.revokeObjectURL(link.href), 1000);
}

$('download-json').addEventListener('click', () =>
  save(JSON.stringify(state.schedule, null, 2), 'application/json', 'json'));
$('download-bvh').addEventListener('click', async () => {
  const bytes = state.animation.format === 'bvh' ? state.animation.bytes : await generate(state.file, 'bvh');
  save(bytes, 'application/x-bvh', 'bvh');
});
$('download-glb').addEventListener('click', async () => {
  const bytes = state.animation.format === 'glb' ? state.animation.bytes : await generate(state.file, 'glb');
  save(bytes, 'model/gltf-binary', 'glb');
});

$('base').placeholder = new URL('.', location.href).href;
// Another service, another contract: ask it what it offers.
$('base').addEventListener('change', discover);
document.body.dataset.state = 'idle';
resize();
discover();
