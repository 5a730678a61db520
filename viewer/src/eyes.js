// The two network input frames (256×256 fisheye crops) with the network's 2D joint estimates
// drawn over them. Each eye is an image canvas under an overlay canvas; the overlay holds only
// the skeleton, so it can be checked on its own.
import { COLORS } from './skeleton.js';

// In the overlay's own pixels (512 across, shown at about 200 CSS pixels).
const LINE_WIDTH_PX = 3.5;
const JOINT_RADIUS_PX = 5;
const OUTLINE_PX = 2;        // a dark edge keeps the lines readable on bright images
const OUTLINE = 'rgba(0, 0, 0, 0.6)';

function base64ToBytes(text) {
  const binary = atob(text);
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
  return bytes;
}

function isPoint(p) {
  return Array.isArray(p) && p.length === 2 && Number.isFinite(p[0]) && Number.isFinite(p[1]);
}

class Eye {
  constructor(figure) {
    this.figure = figure;
    this.image = figure.querySelector('.eye-image');
    this.overlay = figure.querySelector('.eye-overlay');
    this.shown = false;
    this.decoding = false;
    this.pending = null;  // the newest frame that arrived while one was decoding (newest wins)
  }

  // jpeg: base64 text; joints: 16 × ([u, v] | null) in the image's pixels.
  show(jpeg, joints, width, height, skeleton) {
    this.pending = { jpeg, joints, width, height, skeleton };
    if (!this.decoding) this.decodeNext_();
  }

  async decodeNext_() {
    const frame = this.pending;
    this.pending = null;
    if (!frame) return;
    this.decoding = true;
    try {
      if (typeof frame.jpeg !== 'string' || frame.jpeg.length === 0) throw new Error('no image');
      const blob = new Blob([base64ToBytes(frame.jpeg)], { type: 'image/jpeg' });
      const bitmap = await createImageBitmap(blob);
      this.draw_(bitmap, frame);
      bitmap.close();
      this.setShown_(true);
    } catch {
      this.setShown_(false);
    } finally {
      this.decoding = false;
    }
    if (this.pending) this.decodeNext_();
  }

  draw_(bitmap, frame) {
    const width = Number.isFinite(frame.width) && frame.width > 0 ? frame.width : bitmap.width;
    const height = Number.isFinite(frame.height) && frame.height > 0 ? frame.height : bitmap.height;
    if (this.image.width !== bitmap.width || this.image.height !== bitmap.height) {
      this.image.width = bitmap.width;
      this.image.height = bitmap.height;
    }
    this.image.getContext('2d').drawImage(bitmap, 0, 0);
    this.drawSkeleton_(frame.joints, width, height, frame.skeleton);
  }

  drawSkeleton_(joints, width, height, skeleton) {
    const ctx = this.overlay.getContext('2d');
    ctx.clearRect(0, 0, this.overlay.width, this.overlay.height);
    if (!skeleton || !Array.isArray(joints)) return;
    // Pixel (0, 0)'s centre is at (0, 0) in the message, at (0.5, 0.5) pixel widths on a canvas.
    const sx = this.overlay.width / width;
    const sy = this.overlay.height / height;
    const at = (p) => [(p[0] + 0.5) * sx, (p[1] + 0.5) * sy];
    ctx.lineCap = 'round';
    const bones = skeleton.bones
      .map(([child, parent], b) => ({ a: joints[child], b: joints[parent], side: skeleton.boneSides[b] }))
      .filter((bone) => isPoint(bone.a) && isPoint(bone.b));
    // Outlines first, then colours, so no outline crosses a bone drawn earlier.
    for (const outline of [true, false]) {
      ctx.lineWidth = LINE_WIDTH_PX + (outline ? 2 * OUTLINE_PX : 0);
      for (const bone of bones) {
        ctx.strokeStyle = outline ? OUTLINE : COLORS[bone.side];
        ctx.beginPath();
        ctx.moveTo(...at(bone.a));
        ctx.lineTo(...at(bone.b));
        ctx.stroke();
      }
    }
    joints.forEach((p, i) => {
      if (!isPoint(p)) return;
      ctx.beginPath();
      ctx.arc(...at(p), JOINT_RADIUS_PX, 0, 2 * Math.PI);
      ctx.fillStyle = COLORS[skeleton.sides[i] || 'centre'];
      ctx.fill();
      ctx.lineWidth = OUTLINE_PX;
      ctx.strokeStyle = OUTLINE;
      ctx.stroke();
    });
  }

  setShown_(shown) {
    this.shown = shown;
    this.figure.classList.toggle('shown', shown);
    if (!shown) {
      this.image.getContext('2d').clearRect(0, 0, this.image.width, this.image.height);
      this.overlay.getContext('2d').clearRect(0, 0, this.overlay.width, this.overlay.height);
    }
  }

  setStale(stale) {
    this.figure.classList.toggle('stale', stale);
  }
}

export class EyeViews {
  constructor(root) {
    this.eyes = [...root.querySelectorAll('.eye')].map((figure) => new Eye(figure));
  }

  // A `frame` message.
  show(frame, skeleton) {
    const images = [frame.left_jpeg, frame.right_jpeg];
    const joints = Array.isArray(frame.joints_2d) ? frame.joints_2d : [];
    this.eyes.forEach((eye, i) => eye.show(images[i], joints[i], frame.width, frame.height, skeleton));
  }

  // Dims the last images while disconnected; they stay up so the last view can still be read.
  setStale(stale) {
    this.eyes.forEach((eye) => eye.setStale(stale));
  }

  shownCount() {
    return this.eyes.filter((eye) => eye.shown).length;
  }
}
