// The 3D view: the live skeleton over a ground grid, orbitable with the mouse.
//
// Axes. The server sends joints in the left camera's OpenCV axes: x right, y down, z forward,
// pelvis at the origin. three.js is y-up, and a camera at rest looks down −z. We draw
// (x, y, z)_opencv as (x, −y, −z)_three: a 180° rotation about x (a proper rotation, so left and
// right stay where they are). Up becomes +y and the wearer's forward becomes −z. As sent, "up" is
// the camera's −y.
//
// Upright (on by default, a checkbox): the cameras look down (45° on the glasses rig), so in
// camera axes a standing wearer leans away from the viewer. Where the pose carries `down` (the
// headset's IMU, protocol revision 1) upright turns the whole skeleton so that down, smoothed
// over a few frames, points to −y: the body stands as gravity has it, bending over included.
// Without it, upright pitches the skeleton about the x axis so that the pelvis-to-neck
// direction points up. It is a display rotation of the group only; off shows the camera axes
// as sent.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { COLORS } from './skeleton.js';

// The floor, in metres below the pelvis: an adult's hip height (≈ 0.9–1.0 m). The grid is a
// visual reference only; the joints are not fitted to it.
const FLOOR_BELOW_PELVIS_M = 0.95;
const JOINT_RADIUS_M = 0.026;
const HEAD_RADIUS_M = 0.06;
const BONE_RADIUS_M = 0.012;
const BACKGROUND = 0x101216;
// The opening view: in front of the wearer (−z), a little to their right and above, looking at
// the middle of a standing body, far enough to show 1.7 m with a margin.
const CAMERA_POSITION = new THREE.Vector3(1.5, 0.45, -3.0);
const CAMERA_TARGET = new THREE.Vector3(0, -0.12, 0);
const CAMERA_FOV_DEG = 40;
// Smoothing of the upright pitch per pose (about 0.3 s at 30 poses/s), so joint jitter at the
// neck does not swing the feet.
const UPRIGHT_SMOOTHING = 0.12;
const X_AXIS = new THREE.Vector3(1, 0, 0);
const DOWN = new THREE.Vector3(0, -1, 0);

export function opencvToThree(p, out = new THREE.Vector3()) {
  return out.set(p[0], -p[1], -p[2]);
}

const UP = new THREE.Vector3(0, 1, 0);
const scratch = new THREE.Vector3();

// A bone is the unit cylinder stretched from a to b; hidden when an end is missing.
function placeBone(mesh, a, b) {
  const length = a && b ? scratch.subVectors(a, b).length() : 0;
  mesh.visible = length > 1e-6;
  if (!mesh.visible) return;
  mesh.position.addVectors(a, b).multiplyScalar(0.5);
  mesh.quaternion.setFromUnitVectors(UP, scratch.divideScalar(length));
  mesh.scale.set(BONE_RADIUS_M, length, BONE_RADIUS_M);
}

export class SkeletonView {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(BACKGROUND, 1);

    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(CAMERA_FOV_DEG, 1, 0.05, 50);
    this.camera.position.copy(CAMERA_POSITION);

    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.target.copy(CAMERA_TARGET);
    this.controls.enableDamping = true;
    this.controls.minDistance = 0.5;
    this.controls.maxDistance = 12;
    this.controls.addEventListener('change', () => { this.dirty = true; });
    this.controls.update();

    this.scene.add(new THREE.HemisphereLight(0xdde6ff, 0x202530, 2.2));
    const key = new THREE.DirectionalLight(0xffffff, 1.6);
    key.position.set(2, 4, -3);
    this.scene.add(key);

    const grid = new THREE.GridHelper(4, 16, 0x4a5262, 0x262b34);
    grid.position.y = -FLOOR_BELOW_PELVIS_M;
    this.scene.add(grid);

    this.materials = this.makeMaterials_();
    this.jointGeometry = new THREE.SphereGeometry(1, 20, 14);
    this.boneGeometry = new THREE.CylinderGeometry(1, 1, 1, 12);  // unit length along y
    // The pelvis: the origin of every pose, drawn as a fixed joint.
    this.pelvis = new THREE.Mesh(this.jointGeometry, this.materials.centre);
    this.pelvis.scale.setScalar(JOINT_RADIUS_M * 1.2);
    this.scene.add(this.pelvis);

    this.skeleton = null;
    this.group = null;
    this.jointMeshes = [];
    this.boneMeshes = [];
    this.hipBones = [];
    this.greyed = false;
    this.upright = true;
    this.uprightAxis = null;  // smoothed (y, z) of pelvis-to-neck, three.js axes
    this.uprightDown = null;  // smoothed down (three.js axes) where the poses carry it
    this.dirty = true;

    new ResizeObserver(() => this.resize_()).observe(canvas.parentElement);
    this.resize_();
    const loop = () => {
      // Damping keeps the controls moving for a moment after the mouse stops.
      this.controls.update();
      if (this.dirty) {
        this.dirty = false;
        this.renderer.render(this.scene, this.camera);
      }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  makeMaterials_() {
    const make = (color) => new THREE.MeshStandardMaterial({ color, roughness: 0.55, metalness: 0.05 });
    return {
      left: make(COLORS.left),
      right: make(COLORS.right),
      centre: make(COLORS.centre),
      invalid: make(COLORS.invalid),
    };
  }

  // A new joint set (each hello): rebuilds the meshes.
  setSkeleton(skeleton) {
    if (this.group) this.scene.remove(this.group);
    this.skeleton = skeleton;
    this.group = new THREE.Group();
    this.jointMeshes = skeleton.names.map((name, i) => {
      const mesh = new THREE.Mesh(this.jointGeometry, this.materials[skeleton.sides[i]]);
      mesh.scale.setScalar(name === 'head' ? HEAD_RADIUS_M : JOINT_RADIUS_M);
      mesh.visible = false;  // until the first pose
      this.group.add(mesh);
      return mesh;
    });
    this.boneMeshes = skeleton.bones.map((_, b) => {
      const mesh = new THREE.Mesh(this.boneGeometry, this.materials[skeleton.boneSides[b]]);
      mesh.visible = false;
      this.group.add(mesh);
      return mesh;
    });
    // UnrealEgo's thighs hang from the upper arms and the pelvis is not sent, so nothing joins the
    // hips: draw the pelvis (the origin) to each thigh, which makes the body read as one.
    this.hipBones = ['thigh_l', 'thigh_r'].map((name) => skeleton.names.indexOf(name))
      .filter((i) => i >= 0)
      .map((joint) => {
        const mesh = new THREE.Mesh(this.boneGeometry, this.materials.centre);
        mesh.visible = false;
        this.group.add(mesh);
        return { joint, mesh };
      });
    this.scene.add(this.group);
    this.greyed = false;
    this.pelvis.material = this.materials.centre;
    this.dirty = true;
  }

  // One pose message: joints are [x, y, z] in OpenCV axes (see the top of this file).
  setPose(pose) {
    if (!this.skeleton || !Array.isArray(pose.joints)) return;
    const points = this.jointMeshes.map((mesh, i) => {
      const p = pose.joints[i];
      const ok = Array.isArray(p) && p.length === 3 && p.every(Number.isFinite);
      mesh.visible = ok;
      if (ok) opencvToThree(p, mesh.position);
      return ok ? mesh.position : null;
    });
    this.skeleton.bones.forEach(([child, parent], b) => {
      placeBone(this.boneMeshes[b], points[child], points[parent]);
    });
    for (const { joint, mesh } of this.hipBones) placeBone(mesh, points[joint], this.pelvis.position);
    const down = Array.isArray(pose.down) && pose.down.length === 3 && pose.down.every(Number.isFinite)
      ? opencvToThree(pose.down) : null;
    this.updateUpright_(points[this.skeleton.names.indexOf('neck_01')], down);
    this.dirty = true;
  }

  setUpright(upright) {
    this.upright = upright;
    this.uprightAxis = null;
    this.uprightDown = null;
    this.updateUpright_(null, null);
  }

  // With `down` (three.js axes): the rotation taking the smoothed down to −y. Without: the pitch
  // about x that takes the smoothed pelvis-to-neck direction (in the y-z plane) to +y.
  updateUpright_(neck, down) {
    if (this.upright && down && down.lengthSq() > 1e-12) {
      if (!this.uprightDown) this.uprightDown = down.clone().normalize();
      this.uprightDown.lerp(down.normalize(), UPRIGHT_SMOOTHING).normalize();
      if (this.group) this.group.quaternion.setFromUnitVectors(this.uprightDown, DOWN);
      this.dirty = true;
      return;
    }
    this.uprightDown = null;
    if (this.upright && neck) {
      const len = Math.hypot(neck.y, neck.z);
      if (len > 1e-6) {
        const y = neck.y / len;
        const z = neck.z / len;
        if (!this.uprightAxis) this.uprightAxis = { y, z };
        this.uprightAxis.y += UPRIGHT_SMOOTHING * (y - this.uprightAxis.y);
        this.uprightAxis.z += UPRIGHT_SMOOTHING * (z - this.uprightAxis.z);
      }
    }
    // y' = y cos θ − z sin θ, z' = y sin θ + z cos θ; z' = 0 gives θ = atan2(−z, y).
    const angle = this.upright && this.uprightAxis ? Math.atan2(-this.uprightAxis.z, this.uprightAxis.y) : 0;
    if (this.group) this.group.quaternion.setFromAxisAngle(X_AXIS, angle);
    this.dirty = true;
  }

  // Grey while the pose is not live (no signal, or no connection): stale joints, not tracking.
  setGreyed(greyed) {
    if (greyed === this.greyed || !this.skeleton) return;
    this.greyed = greyed;
    const pick = (side) => (greyed ? this.materials.invalid : this.materials[side]);
    this.jointMeshes.forEach((mesh, i) => { mesh.material = pick(this.skeleton.sides[i]); });
    this.boneMeshes.forEach((mesh, b) => { mesh.material = pick(this.skeleton.boneSides[b]); });
    this.hipBones.forEach(({ mesh }) => { mesh.material = pick('centre'); });
    this.pelvis.material = pick('centre');
    this.dirty = true;
  }

  // World-space positions of what is drawn: each visible joint sphere's centre, then both ends of
  // each visible bone (from the bone mesh's own transform, not from the pose message).
  drawnPositions() {
    const out = [];
    const v = new THREE.Vector3();
    this.scene.updateMatrixWorld();
    for (const mesh of [this.pelvis, ...this.jointMeshes]) {
      if (!mesh.visible) continue;
      mesh.getWorldPosition(v);
      out.push([v.x, v.y, v.z]);
    }
    for (const mesh of [...this.boneMeshes, ...this.hipBones.map((h) => h.mesh)]) {
      if (!mesh.visible) continue;
      for (const end of [-0.5, 0.5]) {
        v.set(0, end, 0).applyMatrix4(mesh.matrixWorld);
        out.push([v.x, v.y, v.z]);
      }
    }
    return out;
  }

  resize_() {
    const box = this.canvas.parentElement.getBoundingClientRect();
    const width = Math.max(1, Math.floor(box.width));
    const height = Math.max(1, Math.floor(box.height));
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }
}
