// The WebSocket to ego3dposed: connects, subscribes to the frame stream, hands every JSON message
// to `onMessage`, and reconnects with exponential back-off when the socket closes (the daemon may
// restart at any time).

const INITIAL_RETRY_MS = 500;
const MAX_RETRY_MS = 8000;

// The server's URL: `?ws=ws://host:port/` if given, else the page's own host and port (the daemon
// serves the page and the WebSocket on one port).
export function websocketUrl(location) {
  const override = new URLSearchParams(location.search).get('ws');
  if (override) return override;
  if (!location.host) return 'ws://127.0.0.1:7452/';  // opened from a file: the default port
  return `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/`;
}

export class Connection {
  // handlers: onMessage(msg), onState({state: 'connecting'|'open'|'closed', detail, retryInMs}).
  constructor(url, handlers) {
    this.url = url;
    this.handlers = handlers;
    this.socket = null;
    this.connected = false;
    this.retryMs = INITIAL_RETRY_MS;
    this.retryTimer = null;
    this.lastError = '';
  }

  start() {
    this.connect_();
  }

  connect_() {
    this.retryTimer = null;
    this.handlers.onState({ state: 'connecting', detail: this.url });
    let socket;
    try {
      socket = new WebSocket(this.url);
    } catch (err) {
      // A malformed ?ws= override: retrying will not help, but keep the page alive and say why.
      this.lastError = String(err.message || err);
      this.scheduleRetry_();
      return;
    }
    this.socket = socket;
    socket.addEventListener('open', () => {
      this.connected = true;
      this.lastError = '';
      this.handlers.onState({ state: 'open', detail: this.url });
      socket.send(JSON.stringify({ type: 'subscribe', frames: true }));
    });
    socket.addEventListener('message', (event) => {
      // Binary frames only come after a subscribe to the binary format, which this page never sends.
      if (typeof event.data !== 'string') return;
      let msg;
      try {
        msg = JSON.parse(event.data);
      } catch {
        return;
      }
      if (msg === null || typeof msg !== 'object') return;
      // Back-off restarts only once the server has really accepted us (a server at its client
      // limit accepts the upgrade, sends an error and closes).
      if (msg.type === 'hello') this.retryMs = INITIAL_RETRY_MS;
      if (msg.type === 'error') this.lastError = `${msg.code}: ${msg.message}`;
      this.handlers.onMessage(msg);
    });
    socket.addEventListener('close', (event) => {
      if (this.socket !== socket) return;
      this.socket = null;
      this.connected = false;
      if (!this.lastError && event.code !== 1000 && event.code !== 1005 && event.code !== 1006) {
        this.lastError = `closed (${event.code}${event.reason ? ` ${event.reason}` : ''})`;
      }
      this.scheduleRetry_();
    });
    // 'error' is always followed by 'close', which does the work.
  }

  scheduleRetry_() {
    const delay = this.retryMs;
    this.retryMs = Math.min(MAX_RETRY_MS, this.retryMs * 2);
    this.handlers.onState({ state: 'closed', detail: this.lastError, retryInMs: delay });
    this.retryTimer = setTimeout(() => this.connect_(), delay);
  }
}
