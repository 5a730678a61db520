// The status panel and the connection pill in the header.

function fixed(value, digits) {
  return Number.isFinite(value) ? value.toFixed(digits) : '–';
}

export class StatusPanel {
  constructor(doc) {
    const byId = (id) => doc.getElementById(id);
    this.el = {
      conn: byId('conn'),
      state: byId('state'),
      poseRate: byId('pose-rate'),
      frameRate: byId('frame-rate'),
      serverRate: byId('server-rate'),
      latency: byId('latency'),
      seq: byId('seq'),
      confidence: byId('confidence'),
      clients: byId('clients'),
      drops: byId('drops'),
      source: byId('source'),
      endpoint: byId('endpoint'),
      banner: byId('view3d-banner'),
      stale: byId('view3d-stale'),
    };
    this.server = '';
    this.retryTimer = null;
  }

  setConnection({ state, detail, retryInMs }) {
    const pill = this.el.conn;
    clearInterval(this.retryTimer);
    this.retryTimer = null;
    pill.className = `pill pill-${state}`;
    if (state === 'open') {
      pill.textContent = 'connected';
      pill.title = detail;
    } else if (state === 'connecting') {
      pill.textContent = 'connecting…';
      pill.title = detail;
    } else {
      // Count down to the next attempt so a user sees it is still trying.
      const due = performance.now() + retryInMs;
      const reason = detail ? ` (${detail})` : '';
      const tick = () => {
        const s = Math.max(0, (due - performance.now()) / 1000);
        pill.textContent = `disconnected · retry in ${s.toFixed(1)} s`;
      };
      pill.title = `disconnected${reason}`;
      tick();
      this.retryTimer = setInterval(tick, 100);
    }
  }

  setServer(server) {
    this.server = typeof server === 'string' ? server : '';
  }

  setEndpoint(url) {
    this.el.endpoint.textContent = url;
  }

  setServerError(msg) {
    this.el.conn.title = `server: ${msg.code}: ${msg.message}`;
  }

  setPose(pose) {
    this.el.seq.textContent = Number.isFinite(pose.seq) ? String(pose.seq) : '–';
    const conf = fixed(pose.confidence, 2);
    this.el.confidence.textContent = pose.valid === false ? `${conf} (not valid)` : conf;
    this.el.confidence.className = pose.valid === false ? 'state-invalid' : '';
  }

  setStatus(status) {
    const state = typeof status.state === 'string' ? status.state : '–';
    this.el.state.textContent = state;
    this.el.state.className = `state-${state.replace(/[^a-z_]/g, '')}`;
    this.el.serverRate.textContent =
      `${fixed(status.frames_in_per_s, 1)} / ${fixed(status.frames_out_per_s, 1)} per s`;
    this.el.latency.textContent =
      `${fixed(status.latency_p50_ms, 1)} / ${fixed(status.latency_p99_ms, 1)} ms`;
    this.el.clients.textContent = Number.isFinite(status.clients) ? String(status.clients) : '–';
    const drops = status.drops && typeof status.drops === 'object' ? Object.entries(status.drops) : [];
    const total = drops.reduce((sum, [, n]) => sum + (Number.isFinite(n) ? n : 0), 0);
    this.el.drops.textContent = String(total);
    this.el.drops.title = drops.map(([why, n]) => `${why}: ${n}`).join(', ');
    const source = typeof status.source === 'string' ? status.source : '';
    this.el.source.textContent = source || '–';
    this.el.source.title = this.server;
  }

  setRates(poses, frames) {
    this.el.poseRate.textContent = fixed(poses, 1);
    this.el.frameRate.textContent = fixed(frames, 1);
  }

  // Why the 3D skeleton is grey, or null when it is live.
  setStale(reason) {
    this.el.stale.hidden = !reason;
    if (reason) this.el.stale.textContent = `${reason} · the last pose is shown in grey`;
  }

  // The server's figures are unknown while disconnected.
  clearServer() {
    this.el.state.textContent = '–';
    this.el.state.className = '';
  }

  showBanner(text) {
    this.el.banner.textContent = text;
    this.el.banner.hidden = false;
  }
}
